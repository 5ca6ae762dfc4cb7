"""Do the DQN-family agents learn the paper's cliff walk (its Figure 2) as the paper shows?

    python -m benchmarks.cliffwalk [--agents dqn qr-dqn cqr-dqn-pi] [--slips 0.1 0.01] [--out DIR]

For each slip probability p and agent: trains on the 4 x 8 cliff walk (tabular one-hot input),
prints the greedy path from S (which rows it crosses the cliff columns on; path 1 runs along the
cliff, path 2 keeps a row of margin), the values of the four actions at S next to value
iteration's mean-optimal ones, and plots the learned return quantiles of the greedy action at S
to DIR/cliffwalk_quantiles.png. Writes DIR/cliffwalk.json.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import time

import jax
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from jaxocc import agents  # noqa: E402
from jaxocc.sim import cliffwalk  # noqa: E402
from jaxocc.training.loop import Loop, LoopConfig, split_settings  # noqa: E402

DEFAULT_OUT = pathlib.Path("benchmarks/results")
# The cliff-walk settings (tests/test_dqn.py trains with them too, through `train`).
SETTINGS = dict(gamma=0.99, lr=1e-3, num_envs=16, batch_size=64, buffer_size=50_000, learning_starts=1_000,
                updates_per_step=1, target_period=200, eps_decay_steps=50_000, eps_end=0.1, features=64)
N_QUANTILES = 64  # for the distributional agents


def _loop(name: str, slip: float, overrides: dict):
    env, params = cliffwalk.CliffWalk(), cliffwalk.CliffParams(slip=slip)
    quantiles = {} if agents.fixed_fields(name).get("n_quantiles") == 1 else {"n_quantiles": N_QUANTILES}
    loop_fields, agent_fields = split_settings({**SETTINGS, **quantiles, **overrides})
    agent = agents.make(name, env, params, **agent_fields)
    return agent, Loop(env, params, agent, LoopConfig(**loop_fields)), params


def train(name: str, slip: float, chunks: int = 60, seed: int = 0, **overrides):
    """Train agent `name` on the cliff walk with slip `slip`: (agent, train state, env params).
    `overrides` replace SETTINGS fields."""
    agent, loop, params = _loop(name, slip, overrides)
    ts = loop.init(jax.random.PRNGKey(seed))
    chunk = jax.jit(loop.train_chunk, static_argnums=1)
    for _ in range(chunks):
        ts, _ = chunk(ts, 250)
    return agent, ts.agent, params


def train_seeds(name: str, slip: float, seeds: int, chunks: int = 60, **overrides):
    """`train` of seeds 0 .. seeds-1 in one program (a jax.vmap over the seeds): (agent, the train
    state of each seed, env params). A seed's numbers differ from its `train` run's (another
    program), its outcome is as likely."""
    agent, loop, params = _loop(name, slip, overrides)
    ts = jax.vmap(loop.init)(jax.vmap(jax.random.PRNGKey)(jax.numpy.arange(seeds)))
    chunk = jax.jit(jax.vmap(loop.train_chunk, in_axes=(0, None)), static_argnums=1)
    for _ in range(chunks):
        ts, _ = chunk(ts, 250)
    return agent, [jax.tree.map(lambda x, i=i: x[i], ts.agent) for i in range(seeds)], params


def run(name: str, slip: float, chunks: int, seed: int) -> dict:
    env = cliffwalk.CliffWalk()
    start = time.perf_counter()
    agent, ts, params = train(name, slip, chunks, seed)
    seconds = time.perf_counter() - start
    path = env.greedy_path(lambda o: agent.greedy(ts.params, o), params)
    s0 = env.obs(env.initial_state(None, params), params)
    values = np.asarray(agent.values(ts.params, s0))
    quantiles = np.asarray(agent.net.apply(ts.params, s0))[int(values.argmax())]
    return {
        "agent": name,
        "slip": slip,
        "path_kind": cliffwalk.path_kind(path, params),
        "rows_over_cliff": sorted({r for r, c in path if 0 < c < params.cols - 1}),
        "path": path,
        "values_at_start": values.round(3).tolist(),
        "optimal_mean_values_at_start": cliffwalk.optimal_values(params, SETTINGS["gamma"])[params.rows - 1, 0]
        .round(3).tolist(),
        "quantiles_of_greedy_action": quantiles.round(3).tolist(),
        "env_steps": chunks * 250 * SETTINGS["num_envs"],
        "train_seconds": seconds,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--agents", nargs="+", default=["dqn", "qr-dqn", "cqr-dqn-pi", "cqr-dqn-tau"])
    parser.add_argument("--slips", nargs="+", type=float, default=[0.1, 0.01])
    parser.add_argument("--chunks", type=int, default=60, help="chunks of 250 vector steps of 16 envs")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    if args.chunks <= 0 or any(not 0.0 <= p <= 1.0 for p in args.slips):
        parser.error("--chunks must be > 0 and slips in [0, 1]")
    for name in args.agents:
        if agents.family(name) != "dqn":
            parser.error(f"the cliff walk is discrete: use DQN-family agents, not {name!r}")  # a clear error for an unknown name, before any training
    results = []
    print(f"{'p':>5s} {'agent':12s} {'path':>4s} {'rows':>6s}  values at S (up, down, left, right) | optimal mean")
    for slip in args.slips:
        for name in args.agents:
            r = run(name, slip, args.chunks, args.seed)
            results.append(r)
            print(f"{slip:5.2f} {name:12s} {r['path_kind']:4d} {str(r['rows_over_cliff']):>6s}  "
                  f"{r['values_at_start']} | {r['optimal_mean_values_at_start']}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "cliffwalk.json").write_text(json.dumps(results, indent=2))
    plot(results, args.out / "cliffwalk_quantiles.png")
    print(f"wrote {args.out / 'cliffwalk.json'} and {args.out / 'cliffwalk_quantiles.png'}")
    return results


def plot(results, path):
    slips = sorted({r["slip"] for r in results})
    fig, axes = plt.subplots(1, len(slips), figsize=(5 * len(slips), 4), squeeze=False)
    for ax, slip in zip(axes[0], slips):
        for r in results:
            if r["slip"] == slip and len(r["quantiles_of_greedy_action"]) > 1:
                z = np.asarray(r["quantiles_of_greedy_action"])
                tau = (2 * np.arange(1, len(z) + 1) - 1) / (2 * len(z))
                ax.step(tau, z, where="mid", label=f"{r['agent']} (path {r['path_kind']})")
        ax.set_title(f"return quantiles at S, greedy action, p = {slip}")
        ax.set_xlabel("tau")
        ax.set_ylabel("return")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    main()
