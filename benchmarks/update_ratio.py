"""How many updates per env step are enough? Greedy learning curves of runs trained at several ratios.

    python -m benchmarks.update_ratio RUN_OR_STUDY ... [--eval-steps 5000] [--out benchmarks/results/update_ratio]
        [--add]

Each argument is a training run's folder, or a folder above some (a study's, `checkpoints/`):
every folder under it with a run.json is a run. Its points are its snapshots (the deterministic
policies at each checkpoint, of `jaxocc.train --snapshots` or `benchmarks.study --snapshots`)
and its final policies (policy-seed{i}.msgpack, at the env steps their file records), so a run
trained without snapshots gives its final point. For each point, the policy is evaluated as `jaxocc.evaluate` does (difficulty 5, the
evaluation seed --seed, --eval-steps env steps), and the run's update ratio (updates per env
step: updates_per_step / num_envs) and compute (updates made, training seconds from its
metrics.jsonl) are recorded beside it. OUT/curves.json is rewritten after every snapshot, and a
snapshot already in it (same file digest, same evaluation) is not evaluated again, so a stopped
call resumes. Without `--add` the file holds this call's runs only; with it, the points of the
runs this call does not name are kept beside them (the snapshots are not committed, so a run
trained on another machine stays in the curves only this way), and OUT/curves.json's `commands`
lists every call whose points it holds. OUT/update_ratio.png: per scene and agent, the greedy
collision rate and r_bar against env steps, one line per ratio and variant (the mean over its
runs, each run faint), and each run's last collision rate against the updates it made.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import re
import sys

import numpy as np

from jaxocc.agents import policies
from jaxocc.evaluation.evaluate import DEFAULT_ENVS, evaluate
from jaxocc.evaluation.table import file_digest
from jaxocc.files import FolderLock, atomic_write, check_writable
from jaxocc.sim.scenes import SCENES
from jaxocc.training import read_metrics
from jaxocc.training.config import config_of_record

DEFAULT_OUT = pathlib.Path("benchmarks/results/update_ratio")
SNAPSHOT = re.compile(r"policy-seed(\d+)-(\d+)\.msgpack")
FINAL = re.compile(r"policy-seed(\d+)\.msgpack")


class RatioError(ValueError):
    """A folder that is not a run with snapshots, or a results folder of other evaluations."""


def find_runs(folders) -> list[pathlib.Path]:
    """The run folders (a run.json beside snapshots or final policies) at or under each of `folders`, sorted."""
    runs = []
    for folder in map(pathlib.Path, folders):
        if not folder.is_dir():
            raise RatioError(f"{folder} is not a folder: pass training run folders (jaxocc.train --snapshots --out DIR) "
                             "or a study folder above them")
        found = sorted(p.parent for p in folder.rglob("run.json") if has_policies(p.parent))
        if not found:
            raise RatioError(f"{folder} holds no trained run (a run.json beside snapshots/ or policy-seed*.msgpack): "
                             "train with jaxocc.train --snapshots")
        runs += found
    return sorted(set(runs))


def has_policies(run: pathlib.Path) -> bool:
    """Whether run folder `run` holds a final policy or a snapshot (by name; `points_of` reads them)."""
    snapshots = (run / "snapshots").iterdir() if (run / "snapshots").is_dir() else ()
    return any(FINAL.fullmatch(p.name) for p in run.glob("policy-seed*.msgpack")) or \
        any(SNAPSHOT.fullmatch(p.name) for p in snapshots)


def run_facts(run: pathlib.Path) -> dict:
    """Agent, scene, seed, ratio and per-checkpoint compute of a run folder."""
    try:
        record = json.loads((run / "run.json").read_text())
        cfg = config_of_record(record["config"], record.get("loop"))  # the loop it trained with
        metrics_rows = read_metrics(run) if (run / "metrics.jsonl").is_file() else []
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        raise RatioError(f"{run / 'run.json'} is not a training run's record ({type(e).__name__}: {e})") from None
    loop = cfg.loop_config()
    seconds, elapsed = {}, 0.0
    for row in metrics_rows:  # one line per chunk and seed index; a chunk's speed is the same for every seed
        if row.get("seed", 0) == 0 and row.get("env_steps_per_s"):
            elapsed += cfg.steps_per_chunk / row["env_steps_per_s"]
            seconds[row["env_steps"]] = elapsed
    # The run's other settings (not the ratio's), so that a variant is its own curve.
    variant = ", ".join(f"{k}={v}" for k, v in sorted(dict(cfg.settings).items()) if k != "updates_per_step")
    return {"agent": cfg.agent, "scene": cfg.scenario, "seed": cfg.seed, "num_envs": loop.num_envs,
            "updates_per_step": loop.updates_per_step, "ratio": loop.updates_per_step / loop.num_envs,
            "learning_starts": loop.learning_starts, "seconds": seconds, "variant": variant}


def updates_at(facts: dict, env_steps: int) -> int:
    """Gradient updates made in a run's first `env_steps` env steps (per seed; none before learning_starts)."""
    after = max(0, env_steps - facts["learning_starts"])
    return int(after // facts["num_envs"] * facts["updates_per_step"])


def points_of(run: pathlib.Path) -> list[tuple[int, int, pathlib.Path]]:
    """(seed index, env steps, path) of each snapshot and final policy of a run, in order (a final
    policy at the env steps of a snapshot is the same policy: left out)."""
    found = {}
    for p in sorted(run.glob("policy-seed*.msgpack")):
        m = FINAL.fullmatch(p.name)
        if m:
            try:
                env_steps = int(policies.load(p).meta["env_steps"])
            except (policies.PolicyFileError, KeyError, TypeError, ValueError) as e:
                raise RatioError(f"{p} is not a policy file with its env steps ({e})") from None
            found[(int(m.group(1)), env_steps)] = p
    if (run / "snapshots").is_dir():
        for p in (run / "snapshots").iterdir():
            m = SNAPSHOT.fullmatch(p.name)
            if m:
                found[(int(m.group(1)), int(m.group(2)))] = p
    return sorted((i, steps, p) for (i, steps), p in found.items())


def evaluate_runs(runs: dict, out: pathlib.Path, eval_steps: int, seed: int, command: str, add: bool = False) -> dict:
    """Evaluate every snapshot of `runs` ({run folder: its `run_facts`}) not yet in OUT/curves.json;
    returns the curves: these runs' points, after (with `add`) the file's points of other runs."""
    path = out / "curves.json"
    old, kept, commands = {}, [], [command]
    if path.exists():
        try:
            earlier = json.loads(path.read_text())
            old = {(p["policy"], p["digest"]): p for p in earlier["points"]
                   if p["eval_steps"] == eval_steps and p["eval_seed"] == seed}
            if add:
                names = {str(run) for run in runs}
                kept = [p for p in earlier["points"] if p["run"] not in names]
                commands = [c for c in earlier.get("commands", [earlier["command"]]) if c != command] + [command]
        except (ValueError, KeyError, TypeError) as e:
            raise RatioError(f"{path} is not an update_ratio results file ({type(e).__name__}: {e}); "
                             "choose another --out") from None
    points = list(kept)
    for run, facts in runs.items():
        limit = SCENES[facts["scene"]].time_limit
        for index, env_steps, policy in points_of(run):
            digest = file_digest(policy)
            point = old.get((str(policy), digest))
            if point is None:
                summary = evaluate(str(policy), facts["scene"], steps=eval_steps, seed=seed,
                                   num_envs=min(DEFAULT_ENVS, max(1, eval_steps // limit)))["summary"]
                point = {"policy": str(policy), "digest": digest, "run": str(run),
                         **{k: facts[k] for k in ("agent", "scene", "ratio", "updates_per_step", "num_envs", "variant")},
                         "seed": facts["seed"] + index, "env_steps": env_steps,
                         "updates": updates_at(facts, env_steps), "train_seconds": facts["seconds"].get(env_steps),
                         "eval_steps": eval_steps, "eval_seed": seed,
                         "collision_pct": summary["collision_pct"], "r_bar": summary["r_bar"],
                         "v_bar": summary["v_bar"]}
                print(f"{facts['scene']:<19} {facts['agent']:<12} ratio 1/{1 / facts['ratio']:g}{curve_name(point)} seed {point['seed']} "
                      f"{env_steps:>7} env steps: {point['collision_pct']:5.1f}% collisions, r_bar {point['r_bar']:7.1f}",
                      flush=True)
            points.append(point)
            atomic_write(path, json.dumps({"command": command, "commands": commands, "points": points}, indent=2))
    return {"command": command, "commands": commands, "points": points}


def curve_name(point: dict) -> str:
    """"" for a run at the defaults but its ratio, else " (SETTINGS)": the run's other settings."""
    return f" ({point['variant']})" if point.get("variant") else ""


def figure(curves: dict, path: pathlib.Path) -> None:
    """Per (scene, agent): collision % and r_bar against env steps (one curve per ratio and variant,
    a run's other settings: the mean over its runs, each run faint), and each run's last snapshot's
    collision % against its updates."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = curves["points"]
    cells = sorted({(p["scene"], p["agent"]) for p in points})
    curves_of = sorted({(p["ratio"], p.get("variant", "")) for p in points})  # one colour each, in every panel
    fig, axes = plt.subplots(len(cells), 3, figsize=(13, 3.2 * len(cells)), squeeze=False)
    for row, (scene, agent) in enumerate(cells):
        mine = [p for p in points if (p["scene"], p["agent"]) == (scene, agent)]
        finals = []  # the final snapshots' collision %, of every ratio
        for ratio, variant in sorted({(p["ratio"], p.get("variant", "")) for p in mine}):
            colour = f"C{curves_of.index((ratio, variant)) % 10}"
            at = [p for p in mine if (p["ratio"], p.get("variant", "")) == (ratio, variant)]
            steps = sorted({p["env_steps"] for p in at})
            for col, key in enumerate(("collision_pct", "r_bar")):
                ax = axes[row, col]
                for run in sorted({p["run"] for p in at}):  # each run faint (two runs may share a seed)
                    xs = sorted((p for p in at if p["run"] == run), key=lambda p: p["env_steps"])
                    ax.plot([p["env_steps"] for p in xs], [p[key] for p in xs], color=colour, alpha=0.25, lw=0.8)
                ax.plot(steps, [np.mean([p[key] for p in at if p["env_steps"] == x]) for x in steps], color=colour,
                        marker="o", ms=3, label=f"1/{1 / ratio:g} update per env step{curve_name(at[0])}")
            last = [max((p for p in at if p["run"] == run), key=lambda p: p["env_steps"]) for run in {p["run"] for p in at}]
            axes[row, 2].scatter([p["updates"] for p in last], [p["collision_pct"] for p in last], color=colour)
            finals += [p["collision_pct"] for p in last]
        for col, label in enumerate(("greedy collision %", "greedy r_bar")):
            axes[row, col].set(xlabel="env steps", ylabel=label, title=f"{agent}, {scene}")
        axes[row, 2].set(xlabel="updates made (final snapshot)", ylabel="greedy collision %", xscale="log",
                         ylim=(-2, max(10.0, 1.1 * max(finals))), title="final collision rate against compute")
        axes[row, 0].legend(fontsize=6, framealpha=0.6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=pathlib.Path, help="run folders, or folders above them (a study's)")
    parser.add_argument("--eval-steps", type=int, default=5_000, help="env steps of each snapshot's evaluation")
    parser.add_argument("--seed", type=int, default=4242, help="the evaluation's seed")
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    parser.add_argument("--add", action="store_true",
                        help="keep OUT's points of runs not named here (runs trained on another machine)")
    args = parser.parse_args(argv)
    command = "python -m benchmarks.update_ratio " + " ".join(sys.argv[1:] if argv is None else argv)
    try:
        if args.eval_steps <= 0:
            raise RatioError(f"--eval-steps must be > 0, got {args.eval_steps}")
        runs = {run: run_facts(run) for run in find_runs(args.runs)}
        for run, facts in runs.items():  # every run's record and scene checked before any evaluation
            if facts["scene"] not in SCENES:
                raise RatioError(f"{run} trained on {facts['scene']}, not a driving scene ({', '.join(SCENES)})")
            if args.eval_steps < SCENES[facts["scene"]].time_limit:
                raise RatioError(f"--eval-steps {args.eval_steps} is shorter than one episode of {facts['scene']} "
                                 f"(its time limit is {SCENES[facts['scene']].time_limit} steps)")
        out = check_writable(args.out)
        with FolderLock(out, command):
            curves = evaluate_runs(runs, out, args.eval_steps, args.seed, command, add=args.add)
            figure(curves, out / "update_ratio.png")
    except ValueError as e:  # RatioError, FolderLockedError, a policy file refused
        parser.exit(2, f"error: {e}\n")
    print(f"{len(curves['points'])} snapshots: {out / 'curves.json'}, {out / 'update_ratio.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
