"""What is the paper's Table 1 in the JAX simulator? Metrics by agent over its seeds, both scenes.

    python -m benchmarks.table1 --backend jax [--steps 10000] [--seeds all | K ...]
        [--checkpoints DIR] [--out DIR]

Evaluates the three planners and every shipped training seed of each agent
(DIR/SCENE/AGENT/seedK/policy-seed0.msgpack, by default under checkpoints/; `--seeds` picks the
seeds, default all) with `jaxocc.evaluate` at difficulty 5, `--steps` env steps each on the same
scenes, and prints one Markdown table per scene: each cell "mean [95% interval] (paper)", the
interval a stratified bootstrap over seeds (rliable) for an agent, over episodes for a planner.
OUT/table1_jax.json is rewritten after every evaluation, and a rerun reuses the evaluations in
it of the same policy files, so a killed table resumes. A run of fewer rows (some `--seeds`, or
a `--checkpoints` with fewer runs) than the table1_jax.json already in OUT writes its table
beside it (table1_jax.DIGEST.json) and keeps the fuller one. One writer per OUT
(OUT/.jaxocc.lock). An agent without a policy file is marked missing, never filled in.
(`jaxocc/evaluation/table.py` does the work.)
"""
from __future__ import annotations

import argparse
import hashlib
import json
import pathlib
import sys

from jaxocc.agents.policies import PolicyFileError
from jaxocc.agents.planners import PLANNERS
from jaxocc.evaluation.table import AGENTS, DEFAULT_CHECKPOINTS, SCENES, chosen_seeds, evaluate_all, markdown, parse_seeds
from jaxocc.files import FolderLock, FolderLockedError, check_writable

DEFAULT_OUT = pathlib.Path("benchmarks/results")


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=["jax"], default="jax",
                        help="jax: our simulator (the SUMO backend is benchmarks.eval_sumo's)")
    parser.add_argument("--steps", type=int, default=10_000, help="env steps per policy, scene and seed")
    parser.add_argument("--seeds", nargs="+", default=["all"], help="training seeds (ids, not a count): all (default) or K ...")
    parser.add_argument("--checkpoints", type=pathlib.Path, default=DEFAULT_CHECKPOINTS)
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    if args.steps <= 0:
        parser.error("--steps must be > 0")
    if not args.checkpoints.is_dir():
        parser.error(f"--checkpoints {args.checkpoints}: no such folder (the shipped agents are in checkpoints/)")
    try:
        seeds = parse_seeds(args.seeds)
        check_writable(args.out)
    except ValueError as e:
        parser.error(str(e))
    path, note = table_path(args.out, planned_rows(args.checkpoints, seeds))
    if note:
        print(f"note: {note}", flush=True)
    try:
        with FolderLock(args.out, "python -m benchmarks.table1 " + " ".join(sys.argv[1:] if argv is None else argv)):
            results = evaluate_all(args.checkpoints, args.steps, seeds, out=path,
                                   log=lambda line: print(line, flush=True))
    except (PolicyFileError, FolderLockedError) as e:
        parser.exit(2, f"error: {e}\n")
    print()
    print(markdown(results))
    print(f"wrote {path}")
    return results


def planned_rows(checkpoints: pathlib.Path, seeds) -> set:
    """The (scene, name, training seed) rows a table of `seeds` from `checkpoints` will have."""
    rows = {(scene, name, None) for scene in SCENES for name in PLANNERS}
    return rows | {(scene, name, str(k)) for scene in SCENES for name in AGENTS
                   for k in chosen_seeds(checkpoints, scene, name, seeds)}


def table_path(out: pathlib.Path, rows: set) -> tuple[pathlib.Path, str]:
    """OUT/table1_jax.json, unless the one there has rows this run lacks (or is not a table):
    then OUT/table1_jax.DIGEST.json beside it. (path, a note saying which; "" for the plain case)."""
    path = out / "table1_jax.json"
    if not path.exists():
        return path, ""
    try:
        results = json.loads(path.read_text())["results"]
        old = {(scene, name, None) if not row["seeds"] else (scene, name, k)
               for scene, names in results.items() for name, row in names.items()
               for k in (row["per_seed"] or [None])}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        old = None
    if old is not None and old <= rows:
        return path, ""
    other = out / f"table1_jax.{hashlib.sha256(json.dumps(sorted(map(str, rows))).encode()).hexdigest()[:8]}.json"
    why = "is not a table1_jax file" if old is None else f"has {len(old - rows)} of its {len(old)} rows that this run lacks"
    return other, f"{path} {why}: it is kept, and this run's table goes to {other}"


if __name__ == "__main__":
    main()
