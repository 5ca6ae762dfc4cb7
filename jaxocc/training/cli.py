"""`python -m jaxocc.train`: the training CLI (see `jaxocc.training.run` for what a run writes)."""
from __future__ import annotations

import argparse
import pathlib
import sys

from jaxocc import agents
from jaxocc.sim.scenes import SCENES
from jaxocc.training.config import RunConfig, parse_settings
from jaxocc.training.run import TrainingError, train


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description="Train a jaxocc agent (see jaxocc.training.run).")
    parser.add_argument("--agent", required=True, help=f"one of: {', '.join(agents.AGENTS)}")
    parser.add_argument("--scenario", "--env", dest="scenario", default="pedestrian_crossing",
                        help=f"a scene ({', '.join(SCENES)}) or a gymnax task, gymnax:ENV-ID (e.g. gymnax:CartPole-v1)")
    parser.add_argument("--steps", type=int, default=500_000, help="env steps per seed")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=pathlib.Path, default=None, help="default runs/AGENT-SCENARIO")
    parser.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.msgpack")
    parser.add_argument("--chunk", type=int, default=250, help="vector steps per compiled chunk")
    parser.add_argument("--checkpoint-every", type=int, default=50_000, help="env steps per seed")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config field")
    parser.add_argument("--snapshots", action="store_true",
                        help="also write the policies at every checkpoint to OUT/snapshots (for learning curves)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    try:
        cfg = RunConfig(agent=args.agent, scenario=args.scenario, steps=args.steps, seeds=args.seeds,
                        seed=args.seed, chunk=args.chunk, checkpoint_every=args.checkpoint_every,
                        settings=parse_settings(args.set)).validate()
        out = args.out or pathlib.Path("runs") / f"{args.agent}-{args.scenario.replace(':', '-')}"
        if cfg.steps_trained != cfg.steps:
            print(f"note: --steps {cfg.steps:,} trains {cfg.steps_trained:,} env steps per seed: a run trains whole "
                  f"chunks of {cfg.steps_per_chunk:,} env steps (--chunk {cfg.chunk} vector steps of all envs); "
                  "a smaller --chunk gives a finer count", file=sys.stderr)
        train(cfg, out, resume=args.resume, progress=not args.no_progress, snapshots=args.snapshots,
              command=" ".join(["python -m jaxocc.train"] + (sys.argv[1:] if argv is None else list(argv))))
    except (ValueError, FileExistsError, TrainingError) as e:
        parser.exit(2, f"error: {e}\n")
    print(f"trained {cfg.agent} on {cfg.scenario}: {out}")
