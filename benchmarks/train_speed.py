"""Training speed of each agent family on both scenes at the default config.

    python -m benchmarks.train_speed [--families dqn sac] [--chunks 3] [--out DIR]

For each family (its representative agent: qr-dqn, qr-sac; the other agents of a family differ
only in the value and target, which cost the same) and scene: builds the default run of
`python -m jaxocc.train` (one seed), compiles it, times `--chunks` chunks of 250 vector steps
after the compiled first one, and prints env-steps/s, updates/s and the projected time of a
500k-step run. Writes DIR/train_speed.json.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import platform
import time

import jax

from jaxocc.training import RunConfig
from jaxocc.training.run import Run

DEFAULT_OUT = pathlib.Path("benchmarks/results")
AGENT_OF_FAMILY = {"dqn": "qr-dqn", "sac": "qr-sac"}
PAPER_STEPS = 500_000


def measure(agent: str, scenario: str, chunks: int) -> dict:
    run = Run(RunConfig(agent=agent, scenario=scenario, steps=PAPER_STEPS))
    start = time.perf_counter()
    ts = run.init()
    ts, m = run.train_chunk(ts)  # compiles; also fills the buffer past learning_starts
    jax.block_until_ready(m)
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    for _ in range(chunks):
        ts, m = run.train_chunk(ts)
    jax.block_until_ready(m)
    seconds = time.perf_counter() - start
    env_steps = chunks * run.steps_per_chunk
    updates = chunks * run.cfg.chunk * run.loop.cfg.updates_per_step
    return {
        "agent": agent, "scenario": scenario, "num_envs": run.loop.cfg.num_envs,
        "batch_size": run.loop.cfg.batch_size, "updates_per_step": run.loop.cfg.updates_per_step,
        "env_steps_per_s": env_steps / seconds, "updates_per_s": updates / seconds,
        "first_chunk_with_compile_s": compile_s,
        "projected_500k_minutes": PAPER_STEPS / (env_steps / seconds) / 60 + compile_s / 60,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--families", nargs="+", default=list(AGENT_OF_FAMILY), choices=list(AGENT_OF_FAMILY))
    parser.add_argument("--scenes", nargs="+", default=["pedestrian_crossing", "curved_road"])
    parser.add_argument("--chunks", type=int, default=3)
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    if args.chunks <= 0:
        parser.error("--chunks must be > 0")
    results = []
    print(f"{'agent':8s} {'scene':20s} {'env-steps/s':>12s} {'updates/s':>10s} {'500k run (min)':>15s}")
    for fam in args.families:
        for scene in args.scenes:
            r = measure(AGENT_OF_FAMILY[fam], scene, args.chunks)
            results.append(r)
            print(f"{r['agent']:8s} {scene:20s} {r['env_steps_per_s']:12,.0f} {r['updates_per_s']:10,.0f} "
                  f"{r['projected_500k_minutes']:15.1f}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "train_speed.json"
    path.write_text(json.dumps({"machine": platform.processor() or platform.machine(),
                                "devices": [str(d) for d in jax.devices()], "results": results}, indent=2))
    print(f"wrote {path}")
    return results


if __name__ == "__main__":
    main()
