"""Evaluate a policy (a planner or an exported agent) with deterministic actions.

    python -m jaxocc.evaluate --policy aware --scenario curved_road [--steps 10000] [--seeds 3]
    python -m jaxocc.evaluate --policy checkpoints/curved_road/qr-dqn/seed0/policy-seed0.msgpack

Runs `num_envs` auto-reset envs (64; the CLI takes fewer where each would run less than the
scene's time limit, and refuses fewer steps than one episode) at difficulty 5 (by default) for
`steps` env steps per seed (`jaxocc.sim.rollout.stepwise`: the env's step is compiled once per
process and shared by every policy evaluated there, the policy on its own), and reports the paper's metrics (`jaxocc.evaluation.metrics`) with 95% intervals
over episodes and, with several seeds, over seeds. With --out, the JSON file is rewritten after
every seed, so a long evaluation loses nothing done.
"""
from __future__ import annotations

import argparse
import functools
import json
import math
import pathlib
from typing import Callable

import jax

from jaxocc.evaluation import metrics
from jaxocc.agents import planners
from jaxocc.agents.policies import policy_for
from jaxocc.files import atomic_write, check_writable
from jaxocc.sim.env import make
from jaxocc.sim.scenes import SCENES
from jaxocc.sim import rollout

DEFAULT_ENVS = 64
LOG_FIELDS = ("collision", "success", "truncated", "speed", "accel")


def evaluation_log(act: Callable, env, env_params, steps: int, num_envs: int, key, extra=()) -> dict:
    """A log (see jaxocc.evaluation.metrics) of ceil(steps / num_envs) vector steps of act(obs),
    with the `extra` info fields too (e.g. "progress", "lateral_offset": the ego's s and l)."""
    k_reset, k_run = jax.random.split(key)
    record = rollout.fields(*LOG_FIELDS, *extra)
    _, log = rollout.stepwise(env, env_params, _keyless(act), jax.random.split(k_reset, num_envs), k_run,
                              math.ceil(steps / num_envs), record)
    return jax.device_get(log)


@functools.lru_cache(maxsize=8)
def _keyless(act: Callable) -> Callable:
    """act(obs) as rollout's act(obs, key), one function per act: the seeds of one `evaluate` (the
    same act) reuse its compiled program instead of compiling it again for a new lambda."""
    return lambda obs, _: act(obs)


def evaluate(policy: str, scenario: str, steps: int = 10_000, seeds: int = 1, num_envs: int = DEFAULT_ENVS,
             difficulty: int = 5, seed: int = 0, out=None) -> dict:
    """The metrics of `policy` on `scenario`: per seed and over seeds. Writes `out` (JSON) as it goes."""
    if scenario not in SCENES:
        raise ValueError(f"unknown scenario {scenario!r}; valid scenarios: {', '.join(SCENES)}")
    for name, value in (("steps", steps), ("seeds", seeds), ("num_envs", num_envs)):
        if value <= 0:
            raise ValueError(f"{name} must be > 0, got {value}")
    if out is not None:
        if pathlib.Path(out).is_dir():
            raise ValueError(f"out {out} is a folder: name the JSON file to write, e.g. {pathlib.Path(out) / 'r.json'}")
        check_writable(pathlib.Path(out).parent)
    env = make(scenario)
    env_params = env.make_params(difficulty=difficulty)
    act = policy_for(policy, env, env_params)
    result = {"policy": policy, "scenario": scenario, "difficulty": difficulty, "steps_per_seed": steps,
              "num_envs": num_envs, "seed": seed, "per_seed": []}
    for i in range(seeds):
        log = evaluation_log(act, env, env_params, steps, num_envs, jax.random.PRNGKey(seed + i))
        result["per_seed"].append(metrics.summarise(log))
        result["summary"] = metrics.seed_summary(result["per_seed"])
        if out is not None:
            atomic_write(out, json.dumps(result, indent=2))
    return result


def whole_episode_envs(args) -> int:
    """The CLI's env count: --envs, by default DEFAULT_ENVS or fewer, so that each env runs at
    least the scene's time limit (fewer steps finish few episodes, the short ones: collisions).
    ValueError where --steps is shorter than one episode, or --envs gives each env less."""
    layout = SCENES.get(args.scenario)
    if layout is None or args.steps <= 0 or (args.envs is not None and args.envs <= 0):
        return DEFAULT_ENVS if args.envs is None else args.envs  # evaluate() says what is wrong
    limit = layout.time_limit
    if args.steps < limit:
        raise ValueError(f"--steps {args.steps} is shorter than one episode of {args.scenario} (its time limit is "
                         f"{limit} steps): pass --steps {limit} or more")
    if args.envs is None:
        return min(DEFAULT_ENVS, args.steps // limit)
    if math.ceil(args.steps / args.envs) < limit:
        raise ValueError(f"--steps {args.steps} gives each of the --envs {args.envs} envs fewer steps than the time "
                         f"limit of {args.scenario} ({limit}): few episodes finish, the short ones (collisions). "
                         f"Pass --steps {args.envs * limit} or more, or --envs {args.steps // limit} or fewer")
    return args.envs


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True, help=f"{', '.join(planners.PLANNERS)} or a policy .msgpack")
    parser.add_argument("--scenario", default="pedestrian_crossing", help=f"one of: {', '.join(SCENES)}")
    parser.add_argument("--steps", type=int, default=10_000, help="env steps per seed")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", type=int, default=None,
                        help=f"parallel envs (default {DEFAULT_ENVS}, fewer where --steps would give each env less "
                             "than the scene's time limit)")
    parser.add_argument("--difficulty", type=int, default=5)
    parser.add_argument("--out", type=pathlib.Path, default=None)
    args = parser.parse_args(argv)
    try:
        r = evaluate(args.policy, args.scenario, args.steps, args.seeds, whole_episode_envs(args), args.difficulty,
                     args.seed, args.out)
    except ValueError as e:
        parser.exit(2, f"error: {e}\n")
    s = r["summary"]
    print(f"{args.policy} on {args.scenario}: r_bar {s['r_bar']:.2f}, collisions {s['collision_pct']:.2f}%, "
          f"v_bar {s['v_bar']:.2f} m/s, a5 {s['a5']:.2f} m/s^2, {s['episodes']} episodes")
    return r


if __name__ == "__main__":
    main()
