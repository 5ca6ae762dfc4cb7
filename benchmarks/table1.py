"""The paper's Table 1 for our simulator: metrics by agent over its training seeds, both scenes.

    python -m benchmarks.table1 --backend jax [--steps 10000] [--seeds all | K ...]
        [--checkpoints DIR] [--out DIR]

Evaluates the three planners and every shipped training seed of each agent
(DIR/SCENE/AGENT/seedK/policy-seed0.msgpack, by default under checkpoints/; `--seeds` picks the
seeds, default all) with `jaxocc.evaluate` at difficulty 5, `--steps` env steps each on the same
scenes, and prints one Markdown table per scene: each cell "mean [95% interval] (paper)", the
interval a stratified bootstrap over seeds (rliable) for an agent, over episodes for a planner.
OUT/table1_jax.json is rewritten after every evaluation, and a rerun reuses the evaluations in
it of the same policy files, so a killed table resumes. An agent without a policy file is
marked missing, never filled in. (`jaxocc/evaluation/table.py` does the work.)
"""
from __future__ import annotations

import argparse
import pathlib

from jaxocc.evaluation.table import DEFAULT_CHECKPOINTS, evaluate_all, markdown, parse_seeds
from jaxocc.files import check_writable

DEFAULT_OUT = pathlib.Path("benchmarks/results")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=["jax"], default="jax",
                        help="jax: our simulator (the SUMO backend is benchmarks.eval_sumo's)")
    parser.add_argument("--steps", type=int, default=10_000, help="env steps per policy, scene and seed")
    parser.add_argument("--seeds", nargs="+", default=["all"], help="training seeds (ids, not a count): all (default) or K ...")
    parser.add_argument("--checkpoints", type=pathlib.Path, default=DEFAULT_CHECKPOINTS)
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    if args.steps <= 0:
        parser.error("--steps must be > 0")
    try:
        seeds = parse_seeds(args.seeds)
        check_writable(args.out)
    except ValueError as e:
        parser.error(str(e))
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "table1_jax.json"
    results = evaluate_all(args.checkpoints, args.steps, seeds, out=path,
                           log=lambda line: print(line, flush=True))
    print()
    print(markdown(results))
    print(f"wrote {path}")
    return results


if __name__ == "__main__":
    main()
