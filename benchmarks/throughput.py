"""How fast is the JAX simulator? Env-steps per second over batch sizes and host devices.

    python -m benchmarks.throughput [--batch-sizes 1 64 1024 4096] [--devices 1 2] [--out FILE]
    python -m benchmarks.throughput --sumo [--sumo-steps 2000] [--workers 2]

A step is a full auto-reset step (`Env.step` under `jax.vmap`, driven by `jaxocc.sim.rollout`): ego motion on 10 sub-steps
with collision checks, pedestrians, the reward, and the whole 4-channel observation (both OGM
frames, the road raster, the speed plane), plus a fresh episode and its observation for every env.
Actions are uniform over the action box. Steps run inside one `lax.scan` per call; the figure is
the best of `--repeats` timed calls after a compile call. With 2 devices the env axis is sharded
over 2 XLA host devices (`--xla_force_host_platform_device_count=2`), each in its own process.

Two more figures follow, on one device: the same step when info["final_observation"] is used too (a
learner needs it on truncation; otherwise XLA skips it), and a reference: 1024 envs taking a
finite 720-beam LIDAR scan (`jaxocc.sim.observation.scan`) and nothing else.

With --sumo, the same run adds the SUMO figures and the JAX/SUMO ratios:
- `SumoEnv` env-steps/s (a full step: 10 SUMO steps with moveToXY and our collision check, the
  OGM ray-cast from SUMO's poses, the reward), in one process and in --workers processes at once,
  with constant actions (v_f = 8 m/s) and a SUMO reload per episode;
- raw libsumo transitions/s of the same scene: the same reload and actors per episode, then
  10 x (moveToXY of the ego, simulationStep) per 1 s transition, no OGM and no collision check.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import pathlib
import platform
import subprocess
import sys
import time

import numpy as np

# jax, and the modules that import it, are imported inside the functions: a spawned SUMO worker
# re-imports this module, and JAX reads JAX_PLATFORMS (set by `_sumo_worker`) when it is imported.
DEFAULT_OUT = pathlib.Path("benchmarks/results/throughput.json")


def measure(scene: str, batch: int, steps: int, repeats: int, final_obs: bool = False) -> float:
    """Env-steps/s of `batch` auto-reset envs of `scene`, sharded over all local devices.

    With final_obs the finished episodes' last observations are used too (a learner needs them
    to bootstrap truncated episodes); otherwise XLA does not compute them.
    """
    import jax  # not at the top: see the note there
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    import jaxocc
    from jaxocc.sim import rollout

    env = jaxocc.make(scene)
    params = env.make_params(difficulty=5)
    devices = jax.devices()
    if batch % len(devices):
        raise ValueError(f"batch {batch} does not split over {len(devices)} devices")
    sharding = NamedSharding(Mesh(devices, ("env",)), PartitionSpec("env"))
    space = env.action_space(params)

    def act(obs, key):
        return jax.random.uniform(key, (batch, 2), minval=space.low, maxval=space.high)

    def record(obs, reward, terminated, truncated, info):
        total = obs.sum() + reward.sum() + (terminated | truncated).sum()
        return total + info["final_observation"].sum() if final_obs else total

    @jax.jit
    def run(carry, key):
        return rollout.rollout(env, params, act, None, key, steps, record, carry=carry)

    keys = jax.device_put(jax.random.split(jax.random.PRNGKey(0), batch), sharding)
    carry = jax.jit(jax.vmap(env.reset, in_axes=(0, None)), out_shardings=sharding)(keys, params)
    carry, out = jax.block_until_ready(run(carry, jax.random.PRNGKey(1)))
    best = float("inf")
    for i in range(repeats):
        start = time.perf_counter()
        carry, out = jax.block_until_ready(run(carry, jax.random.PRNGKey(2 + i)))
        best = min(best, time.perf_counter() - start)
    return batch * steps / best


def measure_scan(scene: str, batch: int, repeats: int) -> float:
    """Scans/s of a finite 720-beam LIDAR over `batch` envs (reference)."""
    import jax  # not at the top: see the note there

    import jaxocc
    from jaxocc.sim import observation

    env = jaxocc.make(scene)
    params = env.make_params(difficulty=5)
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    _, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    scan = jax.jit(jax.vmap(lambda s: observation.scan(s, params)))
    jax.block_until_ready(scan(state))
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(scan(state))
        best = min(best, time.perf_counter() - start)
    return batch / best


def worker(args) -> dict:
    """Run in a process whose XLA_FLAGS fix the device count; return the figures."""
    import jax  # not at the top: see the note there

    results = {}
    for scene in args.scenes:
        row = {}
        for batch in args.batch_sizes:
            steps = max(args.steps, 8192 // batch)
            if batch % jax.device_count():
                continue
            row[str(batch)] = measure(scene, batch, steps, args.repeats)
        results[scene] = row
    if jax.device_count() == 1:
        results["scan_720_beams_batch_1024"] = {s: measure_scan(s, 1024, args.repeats) for s in args.scenes}
        batch = max(args.batch_sizes)
        steps = max(args.steps, 8192 // batch)
        results["with_final_obs"] = {
            s: {str(batch): measure(s, batch, steps, args.repeats, final_obs=True)} for s in args.scenes
        }
    return results


def sumo_env_rate(scene: str, steps: int) -> float:
    """SumoEnv env-steps/s over `steps` steps (after one untimed episode that compiles)."""
    from sumo_bridge.env import SumoEnv  # not at the top: see the note there

    action = np.array([8.0, 0.0], np.float32)
    with SumoEnv(scene, difficulty=5) as env:
        env.reset(seed=0)
        while not any(env.step(action)[2:4]):
            pass
        done_steps, episode = 0, 1
        start = time.perf_counter()
        while done_steps < steps:
            env.reset(seed=episode)
            episode += 1
            while True:
                done_steps += 1
                if any(env.step(action)[2:4]):
                    break
        return done_steps / (time.perf_counter() - start)


def raw_libsumo_rate(scene: str, transitions: int, per_episode: int = 30) -> float:
    """Raw libsumo transitions/s of `scene`: reload and actors per episode, 10 SUMO steps each."""
    from jaxocc.sim.dynamics import EgoState  # not at the top: see the note there
    from sumo_bridge.env import SumoEnv

    with SumoEnv(scene, difficulty=5) as env:
        n_sub, h = env.params.dynamics.n_substeps, env.step_length
        scenes = [env.sample_scene(seed) for seed in range(transitions // per_episode + 2)]
        count, start = 0, time.perf_counter()
        for scene_state in scenes:
            env.start_episode(scene=scene_state)
            s = 0.0
            for _ in range(per_episode):
                for _ in range(n_sub):
                    s += 8.0 * h
                    env.move_ego(EgoState(s=s, l=0.0, v=8.0, heading=0.0))
                    env.traci.simulationStep()
                count += 1
                if count >= transitions:
                    return count / (time.perf_counter() - start)
        return count / (time.perf_counter() - start)


def _sumo_worker(job):
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    scene, steps = job
    start = time.perf_counter()
    rate = sumo_env_rate(scene, steps)
    return steps, rate, time.perf_counter() - start


def sumo_figures(scenes, steps: int, workers: int) -> dict:
    """SumoEnv rates (one process; `workers` processes at once) and raw libsumo rates per scene."""
    out = {}
    for scene in scenes:
        row = {"sumo_env_1_process": sumo_env_rate(scene, steps),
               "raw_libsumo_transitions": raw_libsumo_rate(scene, steps)}
        with mp.get_context("spawn").Pool(workers) as pool:
            results = pool.map(_sumo_worker, [(scene, steps)] * workers)
        # Steady-state rates of processes running at once add up.
        row[f"sumo_env_{workers}_processes"] = sum(rate for _, rate, _ in results)
        out[scene] = row
    return out


def run_with_devices(n: int, argv) -> dict:
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={n}").strip()
    cmd = [sys.executable, "-m", "benchmarks.throughput", "--worker", *argv]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"benchmark worker with {n} devices failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["pedestrian_crossing", "curved_road"])
    parser.add_argument("--batch-sizes", nargs="+", type=int, default=[1, 64, 1024, 4096])
    parser.add_argument("--devices", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--steps", type=int, default=32, help="scan length per timed call (at least)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    parser.add_argument("--sumo", action="store_true", help="add the SumoEnv and raw libsumo figures")
    parser.add_argument("--sumo-steps", type=int, default=2000, help="timed env steps per SUMO figure")
    parser.add_argument("--workers", type=int, default=2, help="SumoEnv processes for the parallel figure")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if min(args.batch_sizes) <= 0 or min(args.devices) <= 0 or args.steps <= 0 or args.repeats <= 0:
        parser.error("batch sizes, devices, steps and repeats must be > 0")
    if args.sumo_steps <= 0 or args.workers <= 0:
        parser.error("--sumo-steps and --workers must be > 0")
    cores = os.cpu_count() or 1
    if max(args.devices) > cores:
        parser.error(f"--devices {max(args.devices)}: this machine has {cores} CPU cores, so at most {cores} "
                     "host devices (one per core)")
    for n in args.devices:
        if all(b % n for b in args.batch_sizes):
            parser.error(f"--devices {n} divides none of the --batch-sizes {' '.join(map(str, args.batch_sizes))}: "
                         "the envs are split evenly over the devices")
    if args.worker:
        print(json.dumps(worker(args)))
        return None
    import jaxocc  # noqa: F401  (fail early with a clear import error; not at the top: see the note there)

    shared = ["--scenes", *args.scenes, "--batch-sizes", *map(str, args.batch_sizes),
              "--steps", str(args.steps), "--repeats", str(args.repeats)]
    by_devices = {str(n): run_with_devices(n, shared) for n in args.devices}
    from jaxocc.sim.ogm import GridParams

    grid = GridParams()
    report = {
        "what": "env-steps/s of Env.step (auto-reset) under vmap (full step incl. both OGM frames), difficulty 5",
        "grid": {"size": grid.size, "resolution_m": grid.resolution, "behind_m": grid.behind,
                 "max_range_m": grid.max_range, "rays": "exact, one per cell centre and surface sample",
                 "box_samples": grid.box_samples, "ped_samples": grid.ped_samples,
                 "barrier_samples": grid.barrier_samples},
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()},
        "env_steps_per_s": {n: {s: r for s, r in res.items() if s in args.scenes} for n, res in by_devices.items()},
        "reference_scan_720_beams_per_s": by_devices.get("1", {}).get("scan_720_beams_batch_1024"),
        "env_steps_per_s_with_final_obs_1_device": by_devices.get("1", {}).get("with_final_obs"),
    }
    header = f"{'scene':20s} {'devices':>7s} " + " ".join(f"{'B=' + str(b):>11s}" for b in args.batch_sizes)
    print(header)
    best = {}
    for n, res in report["env_steps_per_s"].items():
        for scene, row in res.items():
            cells = " ".join(f"{row[str(b)]:>11,.0f}" if str(b) in row else f"{'-':>11s}" for b in args.batch_sizes)
            print(f"{scene:20s} {n:>7s} {cells}")
            best[scene] = max(best.get(scene, 0.0), max(row.values(), default=0.0))
    if report["reference_scan_720_beams_per_s"]:
        ref = report["reference_scan_720_beams_per_s"]
        print("reference: 720-beam LIDAR scan alone, B=1024: " + ", ".join(f"{s} {v:,.0f}/s" for s, v in ref.items()))
    if report["env_steps_per_s_with_final_obs_1_device"]:
        fin = report["env_steps_per_s_with_final_obs_1_device"]
        print("with info['final_observation'] used too, 1 device: "
              + ", ".join(f"{s} B={b} {v:,.0f}/s" for s, row in fin.items() for b, v in row.items()))
    report["best_env_steps_per_s"] = best
    print("best: " + ", ".join(f"{s} {v:,.0f} env-steps/s" for s, v in best.items()))
    if args.sumo:
        sumo = sumo_figures(args.scenes, args.sumo_steps, args.workers)
        report["sumo"] = sumo
        report["ratios"] = {}
        for scene, row in sumo.items():
            ratios = {"jax_over_sumo_env_1_process": best[scene] / row["sumo_env_1_process"],
                      "jax_over_raw_libsumo": best[scene] / row["raw_libsumo_transitions"]}
            report["ratios"][scene] = ratios
            print(f"{scene:20s} SumoEnv {row['sumo_env_1_process']:,.0f} steps/s (1 process), "
                  f"{row[f'sumo_env_{args.workers}_processes']:,.0f} ({args.workers} processes); raw libsumo "
                  f"{row['raw_libsumo_transitions']:,.0f} transitions/s; JAX/SumoEnv "
                  f"{ratios['jax_over_sumo_env_1_process']:,.0f}x (goal 200x), JAX/raw libsumo "
                  f"{ratios['jax_over_raw_libsumo']:,.0f}x (goal 40x)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2))
    print(f"wrote {args.out}")
    return report


if __name__ == "__main__":
    main()
