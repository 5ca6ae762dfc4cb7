"""Where in the scene's start states does a policy fail? Collision rate by the initial speed.

    python -m benchmarks.initial_speed --scenario curved_road --policies aware PATH ...
        [--episodes 512] [--bins EDGE ...] [--difficulty 5] [--seed 7] [--out FILE]

Each policy drives the same `--episodes` episodes (one reset key each, from `--seed`), with
deterministic actions, from reset to its end (a collision, the time limit or the road's end, at
most the params' `max_steps`). The episodes are binned by the ego's initial speed (m/s, drawn
from the scene's `speed0_range`; `--bins` are the bin edges, which must span that range;
default five equal bins over it)
and each bin's collision rate is printed and written to --out (JSON, default
benchmarks/results/initial_speed_SCENARIO.json), rewritten after each policy.
"""
from __future__ import annotations

import argparse
import json
import pathlib

import jax
import numpy as np

from jaxocc.agents.policies import policy_for
from jaxocc.evaluation.metrics import wilson_ci
from jaxocc.files import atomic_write, check_writable
from jaxocc.sim import rollout
from jaxocc.sim.env import make
from jaxocc.sim.scenes import SCENES


def episodes(act, env, params, keys):
    """(initial speed (E,) m/s, collided (E,) bool) of one episode per key, act(obs) driving: episode
    i resets from split(keys[i])[0] and steps with the keys split from split(keys[i])[1]."""
    k_reset, k_run = jax.vmap(jax.random.split)(keys).transpose(1, 0, 2)
    step_keys = jax.vmap(lambda k: jax.random.split(k, params.max_steps))(k_run).transpose(1, 0, 2)

    def record(obs, state, action, alive, info):
        return alive & info["collision"]

    def run(k_reset, step_keys):
        state0, collided = rollout.episodes(env, params, act, k_reset, int(params.max_steps), record, step_keys)
        return state0.ego.v, collided.any(axis=0)

    return jax.device_get(jax.jit(run)(k_reset, step_keys))


def by_bin(v0, collided, edges) -> list[dict]:
    """Per bin [edges[i], edges[i+1]) (the last one closed): episodes, collisions, % and its 95%
    Wilson interval."""
    rows = []
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        inside = (v0 >= lo) & ((v0 < hi) if i < len(edges) - 2 else (v0 <= hi))
        n, k = int(inside.sum()), int(collided[inside].sum())
        rows.append({"v0": [float(lo), float(hi)], "episodes": n, "collisions": k,
                     "collision_pct": 100.0 * k / n if n else float("nan"), "collision_pct_ci95": list(wilson_ci(k, n))})
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", required=True, help=f"of: {', '.join(SCENES)}")
    parser.add_argument("--policies", nargs="+", required=True, help="planner names or exported policy files")
    parser.add_argument("--episodes", type=int, default=512)
    parser.add_argument("--bins", type=float, nargs="+", default=None, help="bin edges (m/s), increasing")
    parser.add_argument("--difficulty", type=int, default=5)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out", type=pathlib.Path, default=None)
    args = parser.parse_args(argv)
    try:
        if args.scenario not in SCENES:
            raise ValueError(f"unknown scenario {args.scenario!r}; valid scenarios: {', '.join(SCENES)}")
        if args.episodes <= 0:
            raise ValueError(f"--episodes must be > 0, got {args.episodes}")
        env = make(args.scenario)
        params = env.make_params(difficulty=args.difficulty)
        lo, hi = env.layout.ego.speed0_range
        edges = np.asarray(args.bins if args.bins is not None else np.linspace(lo, hi, 6), np.float64)
        if edges.size < 2 or not np.all(np.diff(edges) > 0):
            raise ValueError(f"--bins must be two or more increasing edges (m/s), got {edges.tolist()}")
        if edges[0] > lo or edges[-1] < hi:
            raise ValueError(f"--bins {edges.tolist()} must span the scene's initial speeds [{lo}, {hi}] m/s "
                             "(every episode falls in a bin)")
        out = args.out or pathlib.Path(f"benchmarks/results/initial_speed_{args.scenario}.json")
        check_writable(out.parent)
        acts = {p: policy_for(p, env, params) for p in args.policies}
    except ValueError as e:  # PolicyFileError too
        parser.exit(2, f"error: {e}\n")
    keys = jax.random.split(jax.random.PRNGKey(args.seed), args.episodes)
    result = {"scenario": args.scenario, "difficulty": args.difficulty, "episodes": args.episodes,
              "seed": args.seed, "speed0_range": [lo, hi], "policies": {}}
    for name, act in acts.items():
        v0, collided = episodes(act, env, params, keys)
        rows = by_bin(v0, collided, edges)
        result["policies"][name] = {"collision_pct": 100.0 * float(collided.mean()), "bins": rows}
        atomic_write(out, json.dumps(result, indent=1))
        cells = "  ".join(f"[{r['v0'][0]:g}, {r['v0'][1]:g}) {r['collision_pct']:.0f}% of {r['episodes']}" for r in rows)
        print(f"{name}: {result['policies'][name]['collision_pct']:.1f}% overall; by initial speed (m/s): {cells}")
    print(f"wrote {out}")
    return result


if __name__ == "__main__":
    main()
