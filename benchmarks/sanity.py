"""Do the agents learn standard tasks? Every agent of the registry through the library's own loop
and trainer on gymnax's CartPole-v1 (the DQN family) and Pendulum-v1 (the SAC family).

    python -m benchmarks.sanity [--agents dqn qr-dqn ...] [--set KEY=VALUE ...] [--seeds 1]
        [--cartpole-steps 100000] [--pendulum-steps 50000] [--episodes 100] [--out DIR]

Each run is `jaxocc.training.run.train` of the agent on `gymnax:ENV` (`python -m jaxocc.train
--env gymnax:CartPole-v1` does the same) with the loop's default settings, gamma 0.99 (these
tasks' usual discount) and the `--set` overrides; then its exported deterministic policy file is
loaded (`jaxocc.agents.policies.load`) and scored by the mean undiscounted return over
`--episodes` episodes. The references are what a working agent reaches: CartPole-v1 >= 475
(the task's solved line; 500 is the most), Pendulum-v1 >= -250 (a working SAC: about -150 to
-200; a random policy about -1200). The mean agents (dqn, qr-dqn, sac, qr-sac) must reach them;
the risk-averse ones are reported against the same line (a policy that values the worst quantile
need not maximise the mean return). Prints a table, writes DIR/sanity.json as each run ends, and
exits 1 where a mean agent misses its reference.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxocc import agents
from jaxocc.agents import policies
from jaxocc.files import atomic_write, check_writable
from jaxocc.sim import gymnax_env
from jaxocc.training.config import RunConfig, parse_settings
from jaxocc.training.run import train

DEFAULT_OUT = pathlib.Path("benchmarks/results/sanity")
TASKS = {"dqn": ("gymnax:CartPole-v1", 475.0), "sac": ("gymnax:Pendulum-v1", -250.0)}  # env, reference
MEAN_AGENTS = ("dqn", "qr-dqn", "sac", "qr-sac")
GAMMA = 0.99


def mean_return(policy, env_name: str, episodes: int, seed: int = 0) -> float:
    """The mean undiscounted return of `policy`'s deterministic actions over `episodes` whole
    episodes of `env_name`, all run at once."""
    env, params = gymnax_env.make(env_name)
    horizon = int(params.max_steps_in_episode)
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.PRNGKey(seed), episodes), params)

    def step(carry, key):
        obs, state, total, alive = carry
        obs, state, reward, terminated, info = jax.vmap(env.step_env, in_axes=(0, 0, 0, None))(
            jax.random.split(key, episodes), state, policy.act(obs), params)
        total = total + jnp.where(alive, reward, 0.0)
        return (obs, state, total, alive & ~(terminated | info["truncated"])), None

    carry = (obs, state, jnp.zeros(episodes), jnp.ones(episodes, bool))
    (_, _, total, _), _ = jax.jit(lambda c: jax.lax.scan(step, c, jax.random.split(jax.random.PRNGKey(seed + 1),
                                                                                     horizon)))(carry)
    return float(jnp.mean(total))


def run_one(agent: str, steps: int, seed: int, settings: tuple, episodes: int, folder: pathlib.Path) -> dict:
    """Train `agent` on its family's task into `folder`; its row of the table."""
    env_name, reference = TASKS[agents.family(agent)]
    cfg = RunConfig(agent=agent, scenario=env_name, steps=steps, seed=seed,
                    settings=tuple(sorted({"gamma": GAMMA, **dict(settings)}.items()))).validate()
    start = time.perf_counter()
    train(cfg, folder, progress=False, command=f"benchmarks.sanity {agent} seed {seed}")
    seconds = time.perf_counter() - start
    policy = policies.load(folder / "policy-seed0.msgpack")
    loop = cfg.loop_config()
    ret = mean_return(policy, env_name, episodes)
    return {"agent": agent, "env": env_name, "seed": seed, "env_steps": cfg.steps_trained,
            "updates": cfg.steps_trained // loop.num_envs * loop.updates_per_step,
            "updates_per_env_step": loop.updates_per_step / loop.num_envs, "settings": dict(cfg.settings),
            "mean_return": ret, "reference": reference, "reaches_reference": ret >= reference,
            "must_reach": agent in MEAN_AGENTS, "train_seconds": seconds}


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--agents", nargs="+", default=list(agents.AGENTS))
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a loop or agent setting")
    parser.add_argument("--seeds", type=int, default=1, help="training seeds 0..N-1 of each agent")
    parser.add_argument("--cartpole-steps", type=int, default=100_000, help="env steps of each DQN-family run")
    parser.add_argument("--pendulum-steps", type=int, default=50_000, help="env steps of each SAC-family run")
    parser.add_argument("--episodes", type=int, default=100, help="evaluation episodes per run")
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    try:
        for name in ("seeds", "cartpole_steps", "pendulum_steps", "episodes"):
            if getattr(args, name) <= 0:
                raise ValueError(f"--{name.replace('_', '-')} must be > 0, got {getattr(args, name)}")
        settings = parse_settings(args.set)
        for agent in args.agents:
            RunConfig(agent=agent, scenario=TASKS[agents.family(agent)][0],
                      settings=tuple(sorted({"gamma": GAMMA, **dict(settings)}.items()))).validate()
        check_writable(args.out)
    except ValueError as e:
        parser.exit(2, f"error: {e}\n")
    steps = {"dqn": args.cartpole_steps, "sac": args.pendulum_steps}
    command = "python -m benchmarks.sanity " + " ".join(sys.argv[1:] if argv is None else argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="jaxocc-sanity-") as scratch:
        for agent in args.agents:
            for seed in range(args.seeds):
                row = run_one(agent, steps[agents.family(agent)], seed, settings, args.episodes,
                              pathlib.Path(scratch) / f"{agent}-seed{seed}")
                rows.append(row)
                atomic_write(args.out / "sanity.json", json.dumps({"command": command, "runs": rows}, indent=2))
                print(f"{agent:12s} {row['env']:20s} seed {seed}: mean return {row['mean_return']:8.1f} "
                      f"(reference {row['reference']:g}{', must reach' if row['must_reach'] else ''}) after "
                      f"{row['env_steps']:,} env steps, {row['updates']:,} updates, {row['train_seconds']:.0f} s",
                      flush=True)
    print("\n| agent | env | seeds | mean return | reference | updates per env step |\n|---|---|---|---|---|---|")
    failed = []
    for agent in args.agents:
        mine = [r for r in rows if r["agent"] == agent]
        mean = float(np.mean([r["mean_return"] for r in mine]))
        ok = mean >= mine[0]["reference"]
        if not ok and agent in MEAN_AGENTS:
            failed.append(agent)
        print(f"| {agent} | {mine[0]['env']} | {len(mine)} | {mean:.1f}{'' if ok else ' (below)'} | "
              f"{mine[0]['reference']:g} | {mine[0]['updates_per_env_step']:g} |")
    print(f"\nwrote {args.out / 'sanity.json'}")
    if failed:
        print(f"FAILED: {', '.join(failed)} below the reference", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
