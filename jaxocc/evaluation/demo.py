"""The main job's built-in default: render both scenes, a batched rollout, and the JAX Table 1.

    python -m jaxocc [--out out] [--envs 256] [--steps 60] [--difficulty 5] [--seed 0]
                     [--eval-steps 10000] [--checkpoints checkpoints]

Writes out/<scene>.png (scene and observation) and out/rollout.json, and prints per scene the
episodes finished, collision rate, mean return and speed of a constant-speed driver (the speed
limit, centred in its lane), and the env-steps/s of the batched rollout. Then it evaluates the
three planners and training seed 0 of every shipped agent (checkpoints/SCENE/AGENT/seed0/) for
--eval-steps env steps per scene at difficulty 5 and prints the paper's Table 1 layout
(`jaxocc.evaluation.table`), writing out/table1_jax.json; --eval-steps 0 skips it. All seeds,
with intervals over them: `python -m benchmarks.table1`.
"""
from __future__ import annotations

import argparse
import functools
import json
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxocc
from jaxocc.agents.policies import PolicyFileError
from jaxocc.evaluation import metrics, table
from jaxocc.files import check_writable
from jaxocc.sim import actors, rollout
from jaxocc.sim.render import render
from jaxocc.sim.state import ego_box


@functools.partial(jax.jit, static_argnums=(0, 3))
def _show_frame(env, params, seed: int, steps: int):
    """Reset from `seed`, drive at 80% of the speed limit for `steps` steps; (state, obs)."""
    obs, state = env.reset(jax.random.PRNGKey(seed), params)
    action = jnp.array([0.8 * params.layout.road.speed_limit, 0.0])

    def body(carry, _):
        obs, state, *_ = env.step_env(None, carry[1], action, params)
        return (obs, state), None

    (obs, state), _ = jax.lax.scan(body, (obs, state), None, length=steps)
    return state, obs


def _frame_seed(env, params, steps: int) -> int:
    """A seed whose frame after `steps` steps shows the hazard: a stopped vehicle 10-40 m ahead,
    or a pedestrian already out."""
    for seed in range(200):
        state, _ = _show_frame(env, params, seed, steps)
        lay = params.layout
        if lay.stopped_vehicle is not None:
            car = actors.vehicle_box(state.vehicle, float(state.t) * params.dynamics.step_seconds, lay)
            ahead = np.hypot(*np.asarray(car[:2] - ego_box(state.ego, params)[:2]))
            if bool(state.vehicle.present) and 10.0 < ahead < 40.0:
                return seed
        elif lay.pedestrians is not None and np.asarray(state.peds.t0 <= steps).sum() >= 2:
            return seed
    return 0


def constant_speed_figures(env, params, n_envs: int, steps: int, seed: int):
    """Summary figures of n_envs auto-reset envs driven at the speed limit for `steps` steps."""
    action = jnp.array([float(params.layout.road.speed_limit), 0.0])
    keys = jax.random.split(jax.random.PRNGKey(seed), n_envs)
    record = rollout.fields("collision", "success", "speed")
    run = jax.jit(lambda k: rollout.rollout(env, params, lambda obs, _: jnp.tile(action, (n_envs, 1)), keys, k,
                                            steps, record)[1])
    jax.block_until_ready(run(jax.random.PRNGKey(seed + 1)))  # compile
    start = time.perf_counter()
    log = jax.device_get(jax.block_until_ready(run(jax.random.PRNGKey(seed + 1))))
    seconds = time.perf_counter() - start
    done, collision = np.asarray(log["done"]), np.asarray(log["collision"])
    returns = metrics.episodes(log)["return"]
    episodes = int(done.sum())
    return {
        "episodes": episodes,
        "collision_rate": float(collision.sum() / max(episodes, 1)),
        "mean_return": float(np.mean(returns)) if episodes else float("nan"),
        "mean_speed": float(np.asarray(log["speed"]).mean()),
        "env_steps_per_s": n_envs * steps / seconds,
    }


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(allow_abbrev=False, prog="python -m jaxocc", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out", help="output folder (default: out)")
    parser.add_argument("--envs", type=int, default=256, help="parallel environments (default: 256)")
    parser.add_argument("--steps", type=int, default=60, help="steps per environment (default: 60)")
    parser.add_argument("--difficulty", type=int, default=5, help="1..5 (default: 5)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-steps", type=int, default=10_000,
                        help="env steps per scene for each policy of the table (0: no table)")
    parser.add_argument("--checkpoints", default="checkpoints", help="where the shipped agents are")
    args = parser.parse_args(argv)
    if args.envs <= 0 or args.steps <= 0 or args.eval_steps < 0:
        parser.error("--envs and --steps must be > 0, --eval-steps >= 0")
    if args.eval_steps and not pathlib.Path(args.checkpoints).is_dir():
        parser.error(f"--checkpoints {args.checkpoints}: no such folder (the shipped agents are in checkpoints/)")
    try:
        out = check_writable(args.out)
    except ValueError as err:
        parser.error(str(err))
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for scene in sorted(jaxocc.SCENES):
        env = jaxocc.make(scene)
        try:
            params = env.make_params(difficulty=args.difficulty)
        except ValueError as err:
            parser.error(str(err))
        state, obs = _show_frame(env, params, _frame_seed(env, params, steps=4), steps=4)
        picture = render(out / f"{scene}.png", env, state, obs, params)
        stats = constant_speed_figures(env, params, args.envs, args.steps, args.seed)
        stats["picture"] = picture
        results[scene] = stats
        print(
            f"{scene:20s} episodes {stats['episodes']:5d}  collisions {100 * stats['collision_rate']:5.1f}%  "
            f"return {stats['mean_return']:7.2f}  speed {stats['mean_speed']:5.2f} m/s  "
            f"{stats['env_steps_per_s']:,.0f} env-steps/s  -> {picture}"
        )
    (out / "rollout.json").write_text(json.dumps(results, indent=2))
    if args.eval_steps:
        print(f"\nTable 1 (JAX, difficulty 5, {args.eval_steps} env steps per policy and scene, training seed 0):")
        try:
            evaluated = table.evaluate_all(args.checkpoints, args.eval_steps, seeds=(0,), out=out / "table1_jax.json",
                                           log=lambda line: print(line, flush=True))
        except PolicyFileError as err:
            parser.exit(2, f"error: {err}\n")
        print("\n" + table.markdown(evaluated))
    return results


if __name__ == "__main__":
    main()
