"""The paper's Table 1 for our simulator: metrics by agent, both scenes, the paper's numbers beside.

    python -m benchmarks.table1 --backend jax [--steps 10000] [--seeds 1] [--checkpoints DIR] [--out DIR]

Evaluates the three planners and every shipped agent (DIR/SCENE/AGENT/policy-seed0.msgpack, by
default under checkpoints/) with `jaxocc.evaluate` at difficulty 5, prints the table as Markdown
(each cell "ours (paper)"), and writes OUT/table1_jax.json, rewritten after every evaluation.
An agent without a policy file is marked missing, never filled in. (`jaxocc/evaluation/table.py` does the work.)
"""
from __future__ import annotations

import argparse
import pathlib

from jaxocc.evaluation.table import DEFAULT_CHECKPOINTS, evaluate_all, markdown

DEFAULT_OUT = pathlib.Path("benchmarks/results")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=["jax"], default="jax",
                        help="jax: our simulator (the SUMO backend is benchmarks.eval_sumo's)")
    parser.add_argument("--steps", type=int, default=10_000, help="env steps per scene and seed")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--checkpoints", type=pathlib.Path, default=DEFAULT_CHECKPOINTS)
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    if args.steps <= 0 or args.seeds <= 0:
        parser.error("--steps and --seeds must be > 0")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "table1_jax.json"
    results = evaluate_all(args.checkpoints, args.steps, args.seeds, out=path,
                           log=lambda line: print(line, flush=True))
    print()
    print(markdown(results))
    print(f"\nwrote {path}")
    return results


if __name__ == "__main__":
    main()
