"""Is the training budget enough? The learning curve over a run's last env steps, and its slope.

    python -m benchmarks.budget [RUN ...] [--last 100000] [--window 25000] [--out benchmarks/results/budget.json]

For each run folder (its metrics.jsonl, one line per 4k-env-step chunk; default: seed 0 of every
shipped agent, checkpoints/SCENE/AGENT/seed0) it prints the mean training return, collision
rate and speed in windows of --window env steps over the run's last --last env steps, and the
least-squares slope of the per-chunk return and collision rate against env steps over those
--last steps, per 100k env steps, with its 95% interval (t interval of the slope). A curve is
called flat when that interval holds 0 for both the return and the collision rate (chunks in
which no episode ended are left out). Writes JSON, rewritten after every run.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np
from scipy import stats

from jaxocc.evaluation.table import AGENTS, DEFAULT_CHECKPOINTS, SCENES, policy_path
from jaxocc.files import atomic_write, check_writable
from jaxocc.training import read_metrics

DEFAULT_OUT = pathlib.Path("benchmarks/results/budget.json")
CURVES = ("mean_return", "collision_rate")


def slope(x, y) -> dict:
    """Least-squares slope of y on x with its 95% t interval: {"slope", "ci95": (low, high)}."""
    fit = stats.linregress(x, y)
    half = stats.t.ppf(0.975, len(x) - 2) * fit.stderr
    return {"slope": float(fit.slope), "ci95": (float(fit.slope - half), float(fit.slope + half))}


def check(rows: list, last: int, window: int) -> dict:
    """The windows and slopes (per 100k env steps) of one run's last `last` env steps."""
    end = max(r["env_steps"] for r in rows)
    # a chunk in which no episode ended has no return or collision rate: left out
    tail = [r for r in rows if r["env_steps"] > end - last and r["episodes"] and r["mean_return"] is not None]
    if len(tail) < 3:
        raise ValueError(f"the last {last} env steps hold {len(tail)} chunks; need at least 3")
    windows = []
    for start in range(end - last, end, window):
        w = [r for r in tail if start < r["env_steps"] <= start + window]
        if not w:  # every chunk in `tail` has episodes, so a window with chunks has some
            continue
        eps = sum(r["episodes"] for r in w)
        windows.append({"from": start, "to": start + window, "episodes": eps,
                        "mean_return": sum(r["mean_return"] * r["episodes"] for r in w) / eps,
                        "collision_pct": 100 * sum(r["collision_rate"] * r["episodes"] for r in w) / eps,
                        "mean_speed": float(np.mean([r["mean_speed"] for r in w]))})
    x = np.array([r["env_steps"] for r in tail], float) / 100_000
    slopes = {k: slope(x, [r[k] for r in tail]) for k in CURVES}
    flat = all(s["ci95"][0] <= 0.0 <= s["ci95"][1] for s in slopes.values())
    return {"env_steps": end, "windows": windows, "slopes_per_100k": slopes, "flat": flat}


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=pathlib.Path, help="run folders (default: every shipped seed 0)")
    parser.add_argument("--last", type=int, default=100_000, help="env steps at the end of the run")
    parser.add_argument("--window", type=int, default=25_000, help="env steps per printed window")
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    if args.last <= 0 or args.window <= 0:
        parser.error("--last and --window must be > 0")
    runs = args.runs or [policy_path(DEFAULT_CHECKPOINTS, s, a).parent for s in SCENES for a in AGENTS
                         if policy_path(DEFAULT_CHECKPOINTS, s, a).exists()]
    try:
        check_writable(args.out.parent)
        if not runs:
            raise ValueError(f"no shipped seed-0 run under {DEFAULT_CHECKPOINTS}: name the run folders to check")
    except ValueError as e:
        parser.exit(2, f"error: {e}\n")
    report = {"command": "python -m benchmarks.budget " + " ".join(sys.argv[1:] if argv is None else argv),
              "last": args.last, "window": args.window, "runs": {}}
    for run in runs:
        try:
            result = check(read_metrics(run), args.last, args.window)
        except ValueError as e:
            parser.exit(2, f"error: {e}\n")
        report["runs"][str(run)] = result
        s = result["slopes_per_100k"]
        print(f"{str(run):50s} " + "  ".join(f"{w['from'] // 1000}-{w['to'] // 1000}k: r {w['mean_return']:.0f} "
                                              f"coll {w['collision_pct']:.1f}%" for w in result["windows"]))
        print(f"{'':50s} slope per 100k: return {s['mean_return']['slope']:+.1f} "
              f"[{s['mean_return']['ci95'][0]:+.1f}, {s['mean_return']['ci95'][1]:+.1f}], collisions "
              f"{100 * s['collision_rate']['slope']:+.1f} [{100 * s['collision_rate']['ci95'][0]:+.1f}, "
              f"{100 * s['collision_rate']['ci95'][1]:+.1f}] pts: {'flat' if result['flat'] else 'NOT flat'}")
        args.out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(args.out, json.dumps(report, indent=2))  # rewritten after every run
    print(f"wrote {args.out}")
    return report


if __name__ == "__main__":
    main()
