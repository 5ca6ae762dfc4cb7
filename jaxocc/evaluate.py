"""Evaluate a policy (a planner or an exported agent) with deterministic actions.

    python -m jaxocc.evaluate --policy aware --scenario curved_road [--steps 10000] [--seeds 3]
    python -m jaxocc.evaluate --policy checkpoints/curved_road/qr-dqn/policy-seed0.msgpack

Runs `num_envs` auto-reset envs at difficulty 5 (by default) for `steps` env steps per seed in
one compiled `lax.scan`, and reports the paper's metrics (`jaxocc.metrics`) with 95% intervals
over episodes and, with several seeds, over seeds. With --out, the JSON file is rewritten after
every seed, so a long evaluation loses nothing done.
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib
from typing import Callable

import jax

from jaxocc import metrics, planners, policies
from jaxocc.env import make
from jaxocc.scenes import SCENES
from jaxocc.wrappers import AutoReset

LOG_FIELDS = ("collision", "success", "truncated", "speed", "accel")


def policy_for(policy: str, env, env_params) -> Callable:
    """act(obs) -> action for a planner name or an exported policy file; clear errors otherwise."""
    if policy in planners.PLANNERS:
        return planners.for_env(policy, env, env_params)
    path = pathlib.Path(policy)
    if not path.suffix == ".msgpack" and not path.exists():
        raise ValueError(f"unknown planner {policy!r}; valid planners: {', '.join(planners.PLANNERS)}, "
                         "or the path of an exported policy (.msgpack)")
    loaded = policies.load(path)
    if loaded.scenario != env.name:
        raise policies.PolicyFileError(
            f"{path} was trained on {loaded.scenario!r}; evaluate it on that scenario, not {env.name!r}")
    loaded.check_obs_shape(env.observation_shape(env_params))
    return loaded.act


def rollout(act: Callable, env, env_params, steps: int, num_envs: int, key, extra=()) -> dict:
    """A log (see jaxocc.metrics) of ceil(steps / num_envs) vector steps of `act`, with the
    `extra` info fields too (e.g. "progress", "lateral_offset": the ego's s and l)."""
    auto = AutoReset(env)
    n_steps = math.ceil(steps / num_envs)
    k_reset, k_run = jax.random.split(key)
    obs, state = jax.vmap(auto.reset, in_axes=(0, None))(jax.random.split(k_reset, num_envs), env_params)

    def body(carry, k):
        obs, state = carry
        obs, state, reward, done, info = jax.vmap(auto.step, in_axes=(0, 0, 0, None))(
            jax.random.split(k, num_envs), state, act(obs), env_params)
        return (obs, state), dict({f: info[f] for f in LOG_FIELDS + tuple(extra)}, reward=reward, done=done)

    run = jax.jit(lambda c, ks: jax.lax.scan(body, c, ks)[1])
    return jax.device_get(run((obs, state), jax.random.split(k_run, n_steps)))


def evaluate(policy: str, scenario: str, steps: int = 10_000, seeds: int = 1, num_envs: int = 64,
             difficulty: int = 5, seed: int = 0, out=None) -> dict:
    """The metrics of `policy` on `scenario`: per seed and over seeds. Writes `out` (JSON) as it goes."""
    if scenario not in SCENES:
        raise ValueError(f"unknown scenario {scenario!r}; valid scenarios: {', '.join(SCENES)}")
    for name, value in (("steps", steps), ("seeds", seeds), ("num_envs", num_envs)):
        if value <= 0:
            raise ValueError(f"{name} must be > 0, got {value}")
    env = make(scenario)
    env_params = env.make_params(difficulty=difficulty)
    act = policy_for(policy, env, env_params)
    result = {"policy": policy, "scenario": scenario, "difficulty": difficulty, "steps_per_seed": steps,
              "num_envs": num_envs, "seed": seed, "per_seed": []}
    for i in range(seeds):
        log = rollout(act, env, env_params, steps, num_envs, jax.random.PRNGKey(seed + i))
        result["per_seed"].append(metrics.summarise(log))
        result["summary"] = metrics.over_seeds(result["per_seed"]) if seeds > 1 else result["per_seed"][0]
        if out is not None:
            out = pathlib.Path(out)
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(result, indent=2))
    return result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True, help=f"{', '.join(planners.PLANNERS)} or a policy .msgpack")
    parser.add_argument("--scenario", default="pedestrian_crossing", help=f"one of: {', '.join(SCENES)}")
    parser.add_argument("--steps", type=int, default=10_000, help="env steps per seed")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--difficulty", type=int, default=5)
    parser.add_argument("--out", type=pathlib.Path, default=None)
    args = parser.parse_args(argv)
    try:
        r = evaluate(args.policy, args.scenario, args.steps, args.seeds, args.envs, args.difficulty,
                     args.seed, args.out)
    except ValueError as e:
        parser.exit(2, f"error: {e}\n")
    s = r["summary"]
    print(f"{args.policy} on {args.scenario}: r_bar {s['r_bar']:.2f}, collisions {s['collision_pct']:.2f}%, "
          f"v_bar {s['v_bar']:.2f} m/s, a5 {s['a5']:.2f} m/s^2, {s['episodes']} episodes")
    return r


if __name__ == "__main__":
    main()
