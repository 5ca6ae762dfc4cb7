"""Training speed of each agent family on both scenes at the default config.

    python -m benchmarks.train_speed [--families dqn sac] [--chunks 3] [--out DIR] [--compare-seeds N]
        [--updates-per-step 1 [2 4 ...]]

For each family (its representative agent: qr-dqn, qr-sac; the other agents of a family differ
only in the value and target, which cost the same) and scene: builds the default run of
`python -m jaxocc.train` (one seed), compiles it, times `--chunks` chunks of 250 vector steps
after the compiled first one, and prints env-steps/s, updates/s and the projected time of a
500k-step run. Writes DIR/train_speed.json. `--updates-per-step K ...` times each update ratio
(K gradient updates per vector step of 16 envs; the default config's is 1) side by side, the
cost of a larger training budget.

`--compare-seeds N` also measures the two ways to train N seeds on this machine side by side: one
program with the N seeds vmapped (`jaxocc.train --seeds N`, all cores), and N separate
processes of one seed each, run at once, each pinned to its core (as `benchmarks.study` runs
them); env-steps/s summed over the seeds.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import shutil
import subprocess
import sys
import tempfile
import time

import jax

from jaxocc.training import RunConfig
from jaxocc.training.run import Run

DEFAULT_OUT = pathlib.Path("benchmarks/results")
AGENT_OF_FAMILY = {"dqn": "qr-dqn", "sac": "qr-sac"}
PAPER_STEPS = 500_000


def measure(agent: str, scenario: str, chunks: int, seeds: int = 1, updates_per_step: int = 1) -> dict:
    """Env-steps/s (summed over `seeds` vmapped seeds) of the default run (with
    `updates_per_step`) after its compile."""
    settings = () if updates_per_step == 1 else (("updates_per_step", updates_per_step),)
    run = Run(RunConfig(agent=agent, scenario=scenario, steps=PAPER_STEPS, seeds=seeds, settings=settings).validate())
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
    env_steps = seeds * chunks * run.steps_per_chunk
    updates = seeds * chunks * run.cfg.chunk * run.loop.cfg.updates_per_step
    return {
        "agent": agent, "scenario": scenario, "seeds": seeds, "num_envs": run.loop.cfg.num_envs,
        "batch_size": run.loop.cfg.batch_size, "updates_per_step": run.loop.cfg.updates_per_step,
        "env_steps_per_s": env_steps / seconds, "updates_per_s": updates / seconds,
        "first_chunk_with_compile_s": compile_s,
        "projected_500k_minutes": PAPER_STEPS / (env_steps / seconds / seeds) / 60 + compile_s / 60,
    }


def separate_processes(family: str, scenario: str, chunks: int, n: int) -> float:
    """Env-steps/s summed over n one-seed processes run at once, each pinned to one core."""
    cores = sorted(os.sched_getaffinity(0))
    with tempfile.TemporaryDirectory() as tmp:
        procs = []
        for i in range(n):
            pin = ["taskset", "-c", str(cores[i % len(cores)])] if shutil.which("taskset") else []
            procs.append(subprocess.Popen(pin + [sys.executable, "-m", "benchmarks.train_speed", "--families", family,
                                                 "--scenes", scenario, "--chunks", str(chunks), "--out", f"{tmp}/{i}"],
                                          stdout=subprocess.DEVNULL))
        if any(p.wait() for p in procs):
            raise RuntimeError("a timing process failed")
        return sum(json.loads(pathlib.Path(f"{tmp}/{i}/train_speed.json").read_text())["results"][0]["env_steps_per_s"]
                   for i in range(n))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--families", nargs="+", default=list(AGENT_OF_FAMILY), choices=list(AGENT_OF_FAMILY))
    parser.add_argument("--scenes", nargs="+", default=["pedestrian_crossing", "curved_road"])
    parser.add_argument("--chunks", type=int, default=3)
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    parser.add_argument("--updates-per-step", type=int, nargs="+", default=[1], metavar="K",
                        help="update ratios to time (updates per vector step of 16 envs)")
    parser.add_argument("--compare-seeds", type=int, default=0, metavar="N",
                        help="also time N vmapped seeds against N pinned one-seed processes")
    args = parser.parse_args(argv)
    if args.chunks <= 0:
        parser.error("--chunks must be > 0")
    if args.compare_seeds < 0:
        parser.error("--compare-seeds must be >= 0")
    if min(args.updates_per_step) <= 0:
        parser.error("--updates-per-step must be > 0")
    results = []
    print(f"{'agent':8s} {'scene':20s} {'updates/vstep':>13s} {'env-steps/s':>12s} {'updates/s':>10s} {'500k run (min)':>15s}")
    for fam in args.families:
        for scene in args.scenes:
            for k in args.updates_per_step:
                r = measure(AGENT_OF_FAMILY[fam], scene, args.chunks, updates_per_step=k)
                results.append(r)
                print(f"{r['agent']:8s} {scene:20s} {k:13d} {r['env_steps_per_s']:12,.0f} {r['updates_per_s']:10,.0f} "
                      f"{r['projected_500k_minutes']:15.1f}", flush=True)
    seeds = []
    if args.compare_seeds:
        n = args.compare_seeds
        print(f"\n{n} seeds: {'agent':8s} {'scene':20s} {'vmapped':>12s} {'separate':>12s}  (env-steps/s, all seeds)")
        for fam in args.families:
            for scene in args.scenes:
                vmapped = measure(AGENT_OF_FAMILY[fam], scene, args.chunks, seeds=n)["env_steps_per_s"]
                separate = separate_processes(fam, scene, args.chunks, n)
                seeds.append({"agent": AGENT_OF_FAMILY[fam], "scenario": scene, "seeds": n,
                              "vmapped_env_steps_per_s": vmapped, "separate_env_steps_per_s": separate})
                print(f"{'':9s} {AGENT_OF_FAMILY[fam]:8s} {scene:20s} {vmapped:12,.0f} {separate:12,.0f}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "train_speed.json"
    path.write_text(json.dumps({"machine": platform.processor() or platform.machine(),
                                "devices": [str(d) for d in jax.devices()], "results": results,
                                "seeds_comparison": seeds}, indent=2))
    print(f"wrote {path}")
    return results


if __name__ == "__main__":
    main()
