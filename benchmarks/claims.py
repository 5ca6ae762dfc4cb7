"""The study's claims, checked on its tables: does the paper's headline hold, in JAX and in SUMO?

    python -m benchmarks.claims [--jax benchmarks/results/table1_jax.json]
        [--sumo benchmarks/results/sumo/table1_sumo.json] [--out benchmarks/results/claims.json]

Reads the tables `benchmarks.table1` and `benchmarks.eval_sumo` wrote (either may be left out
with --jax none / --sumo none) and, per simulator and scene, prints and writes (JSON) a verdict
for each claim of the study (issue 15, section 4), from the rows' means and 95% intervals (over
training seeds where a row has two or more, else over the one seed's episodes: `interval`
says which):

- "half": CQR-DQN_pi collides at most half as often as DQN and as QR-DQN, CQR-SAC_pi as SAC and
  QR-SAC. Per pair: the ratio of the mean collision rates, and the verdict "holds" (ratio <= 0.5
  and the intervals apart: the CQR agent's upper end below the other's lower end), "means only"
  (ratio <= 0.5, intervals overlapping, or a row of two seeds, whose bootstrap interval is just
  their range), "fails" (ratio > 0.5, or the other has no collision and the CQR agent has),
  "nothing to halve" (neither collides) or "missing" (a row absent);
- "r_bar": each CQR-_pi agent keeps a mean r_bar of at least 90% of the aware planner's
  ("holds" / "fails" / "missing"), its interval and aware's beside;
- "calibration": the risk-neutral agents (DQN, QR-DQN, SAC, QR-SAC) collide in at least about
  10% of episodes (mean >= 10%), so that "half as often" measures something;
- "safe and faster" (beyond the paper): the learned agents as safe as the aware planner (their
  collision interval overlaps aware's or lies below it: its lower end at most aware's upper end)
  whose mean v_bar is above aware's.
Nothing here evaluates a policy: rerun the tables first. Exit 2 on a missing or unreadable table.
"""
from __future__ import annotations

import argparse
import json
import pathlib

from jaxocc.evaluation.table import AGENTS
from jaxocc.files import atomic_write, check_writable

DEFAULT_JAX = pathlib.Path("benchmarks/results/table1_jax.json")
DEFAULT_SUMO = pathlib.Path("benchmarks/results/sumo/table1_sumo.json")
DEFAULT_OUT = pathlib.Path("benchmarks/results/claims.json")
PAIRS = (("cqr-dqn-pi", ("dqn", "qr-dqn")), ("cqr-sac-pi", ("sac", "qr-sac")))
RISK_NEUTRAL = ("dqn", "qr-dqn", "sac", "qr-sac")
HALF = 0.5  # the CQR agent's collision rate / the risk-neutral one's, at most
R_BAR_SHARE = 0.9  # the CQR agent's r_bar / the aware planner's, at least
CALIBRATION_PCT = 10.0  # a risk-neutral agent's collision rate (%), at least


def read_rows(path: pathlib.Path, simulator: str) -> dict:
    """scene -> name -> row summary (with "seeds": the number of training seeds, 0 for a
    planner) from a table1_jax.json ("results") or table1_sumo.json ("table", its SUMO side).
    ValueError, saying what to run, for a missing file, one that is not such a table, or a row
    without the metrics the claims read."""
    command = "benchmarks.table1" if simulator == "jax" else "benchmarks.eval_sumo"
    try:
        table = json.loads(path.read_text())
        scenes = table["results"] if simulator == "jax" else table["table"]
        rows = {}
        for scene, by_name in scenes.items():
            rows[scene] = {}
            for name, row in by_name.items():
                summary = row["summary"] if simulator == "jax" else (row["summary"] or {}).get("sumo")
                if summary:
                    rows[scene][name] = dict(summary, seeds=len(row["seeds"]))
                    need = ["collision_pct", "r_bar", "v_bar"]
                    need += ([f"{k}_seeds_ci95" for k in need] if len(row["seeds"]) >= 2
                             else ["collision_pct_ci95", "r_bar_ci95"])
                    lacking = [k for k in need if k not in summary]
                    if lacking:
                        raise KeyError(f"{scene}/{name} has no {', '.join(lacking)}")
        return rows
    except FileNotFoundError:
        raise ValueError(f"no {simulator.upper()} table at {path}: run python -m {command} first") from None
    except (OSError, json.JSONDecodeError, KeyError, TypeError, AttributeError) as e:
        raise ValueError(f"{path} is not a {simulator.upper()} table ({type(e).__name__}: {e}): pass the JSON "
                         f"python -m {command} writes, or rerun it") from None


def interval(row: dict, key: str) -> tuple[float, float, str] | None:
    """(low, high, over) of a row's 95% interval of `key`: over seeds where it has two or more,
    else over its episodes (stored as a half-width for r_bar, a pair for rates); None where the
    table has none (v_bar of one seed)."""
    if row["seeds"] >= 2:
        lo, hi = row[f"{key}_seeds_ci95"]
        return float(lo), float(hi), "seeds"
    ci = row.get(f"{key}_ci95")
    if ci is None:
        return None
    if isinstance(ci, (list, tuple)):
        return float(ci[0]), float(ci[1]), "episodes"
    return row[key] - ci, row[key] + ci, "episodes"


def cell(row: dict, key: str) -> dict:
    """A row's metric: its mean, 95% interval (or None) and what the interval is over ("none"
    where the table has no interval)."""
    ci = interval(row, key)
    return {"mean": row[key], "ci95": None if ci is None else list(ci[:2]),
            "interval": "none" if ci is None else ci[2], "seeds": row["seeds"]}


def half(cqr: dict | None, other: dict | None) -> dict:
    """The "half" verdict of a CQR agent's row against a risk-neutral one's (see the module doc)."""
    if cqr is None or other is None:
        return {"verdict": "missing"}
    a, b = cell(cqr, "collision_pct"), cell(other, "collision_pct")
    if b["mean"] == 0:  # nothing to halve: no ratio
        return {"verdict": "fails" if a["mean"] > 0 else "nothing to halve", "ratio": None,
                "intervals_apart": False, "cqr": a, "other": b}
    ratio = a["mean"] / b["mean"]
    two_seeds = 2 in (a["seeds"], b["seeds"])  # two seeds' bootstrap interval is just their range
    apart = not two_seeds and a["ci95"][1] < b["ci95"][0]  # False where an end is nan
    verdict = "fails" if ratio > HALF else ("holds" if apart else "means only")
    return {"verdict": verdict, "ratio": ratio, "intervals_apart": apart, "cqr": a, "other": b}


def scene_claims(rows: dict) -> dict:
    """The verdicts of one simulator's scene (see the module doc)."""
    aware = rows.get("aware")
    out = {"half": {}, "r_bar": {}, "calibration": {}, "safe_and_faster": None}
    for cqr, others in PAIRS:
        for other in others:
            out["half"][f"{cqr} vs {other}"] = half(rows.get(cqr), rows.get(other))
        if cqr not in rows or aware is None:
            out["r_bar"][cqr] = {"verdict": "missing"}
        else:
            share = rows[cqr]["r_bar"] / aware["r_bar"] if aware["r_bar"] > 0 else None
            verdict = "undefined (aware's r_bar <= 0)" if share is None else "holds" if share >= R_BAR_SHARE else "fails"
            out["r_bar"][cqr] = {"verdict": verdict, "share_of_aware": share,
                                 "cqr": cell(rows[cqr], "r_bar"), "aware": cell(aware, "r_bar")}
    for name in RISK_NEUTRAL:
        out["calibration"][name] = ({"verdict": "missing"} if name not in rows else
                                    {"verdict": "holds" if rows[name]["collision_pct"] >= CALIBRATION_PCT else "fails",
                                     **cell(rows[name], "collision_pct")})
    if aware is not None:
        _, hi_aware, _ = interval(aware, "collision_pct")
        faster = {}
        for name in AGENTS:
            if name in rows:
                lo, _, _ = interval(rows[name], "collision_pct")
                if lo <= hi_aware and rows[name]["v_bar"] > aware["v_bar"]:  # not worse than aware
                    faster[name] = {"collision_pct": cell(rows[name], "collision_pct"), "v_bar": cell(rows[name], "v_bar")}
        out["safe_and_faster"] = {"agents": faster, "aware": {"collision_pct": cell(aware, "collision_pct"),
                                                              "v_bar": cell(aware, "v_bar")}}
    return out


def _fmt(c: dict) -> str:
    seeds = {0: "no seeds", 1: "1 seed"}.get(c["seeds"], f"{c['seeds']} seeds")
    if c["ci95"] is None:
        return f"{c['mean']:.2f} ({seeds}, no interval)"
    return f"{c['mean']:.2f} [{c['ci95'][0]:.2f}, {c['ci95'][1]:.2f}] ({seeds}, over {c['interval']})"


def report(simulator: str, scene: str, claims: dict) -> list[str]:
    lines = [f"## {simulator.upper()}, {scene}"]
    for pair, h in claims["half"].items():
        if h["verdict"] == "missing":
            lines.append(f"- half, {pair}: missing")
        else:
            ratio = "no ratio" if h["ratio"] is None else f"ratio {h['ratio']:.2f}"
            lines.append(f"- half, {pair}: {h['verdict']} ({ratio}; collisions % "
                         f"{_fmt(h['cqr'])} vs {_fmt(h['other'])})")
    for name, r in claims["r_bar"].items():
        if r["verdict"] == "missing":
            lines.append(f"- r_bar, {name}: missing")
            continue
        share = "" if r["share_of_aware"] is None else f"{100 * r['share_of_aware']:.0f}% of aware's; "
        lines.append(f"- r_bar, {name}: {r['verdict']} ({share}{_fmt(r['cqr'])} vs aware {_fmt(r['aware'])})")
    for name, c in claims["calibration"].items():
        lines.append(f"- calibration, {name}: missing" if c["verdict"] == "missing" else
                     f"- calibration, {name}: {c['verdict']} (collisions % {_fmt(c)})")
    sf = claims["safe_and_faster"]
    if sf is None:
        lines.append("- safe and faster: no aware row")
    else:
        names = ", ".join(f"{n} (collisions % {_fmt(v['collision_pct'])}, v_bar {v['v_bar']['mean']:.2f})"
                          for n, v in sf["agents"].items()) or "none"
        lines.append(f"- safe and faster than aware (collisions % {_fmt(sf['aware']['collision_pct'])}, "
                     f"v_bar {sf['aware']['v_bar']['mean']:.2f}): {names}")
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--jax", default=str(DEFAULT_JAX), help="a table1_jax.json, or none")
    parser.add_argument("--sumo", default=str(DEFAULT_SUMO), help="a table1_sumo.json, or none")
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    sources = {sim: pathlib.Path(p) for sim, p in (("jax", args.jax), ("sumo", args.sumo)) if p != "none"}
    try:
        if not sources:
            raise ValueError("--jax none and --sumo none leave no table to read")
        if args.out.is_dir():
            raise ValueError(f"--out {args.out} is a folder: name the JSON file to write, "
                             f"e.g. {args.out / 'claims.json'}")
        check_writable(args.out.parent)
        tables = {sim: read_rows(path, sim) for sim, path in sources.items()}
    except ValueError as e:
        parser.exit(2, f"error: {e}\n")
    result = {"tables": {sim: str(p) for sim, p in sources.items()}, "claims": {}}
    for sim, rows in tables.items():
        result["claims"][sim] = {}
        for scene in sorted(rows):
            claims = scene_claims(rows[scene])
            result["claims"][sim][scene] = claims
            print("\n".join(report(sim, scene, claims)) + "\n")
    atomic_write(args.out, json.dumps(result, indent=1))
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
