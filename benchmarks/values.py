"""The value probe: why a DQN-family agent drives as it does, along reference episodes.

    python -m benchmarks.values --policy PATH [--scenario S] [--reference aware] [--episodes 4]
        [--seed 0] [--difficulty 5] [--out benchmarks/results/values]

Rolls out the reference planner (default: the aware planner) for `--episodes` episodes of the
policy's scene in JAX (deterministic, no auto-reset) and, at every step of them, asks the agent
for its return distribution (its quantiles) of every action of its trajectory grid: each
action's value under the agent's own measure (mean, q_1, CVaR, ...: its config's `value`) and
under the mean, and the action it would choose. Writes OUT/values-AGENT-SCENE.json (per episode
and step: the ego's s and speed, the reference's action, both values of all 18 actions, the
agent's choice) and OUT/values-AGENT-SCENE.png (per episode: the value under the agent's measure
and under the mean of each action against time, coloured by the action's final speed, and the
chosen action's speed). The SAC family's policy files hold the actor only, so its critic
cannot be probed from them (exit code 2).
"""
from __future__ import annotations

import argparse
import json
import pathlib

import jax
import jax.numpy as jnp
import numpy as np

from jaxocc.agents import losses, planners
from jaxocc.agents.dqn import DQN
from jaxocc.agents.policies import PolicyFileError, load
from jaxocc.files import atomic_write, check_writable
from jaxocc.sim.env import make
from jaxocc.sim.scenes import SCENES

DEFAULT_OUT = pathlib.Path("benchmarks/results/values")


def reference_episodes(env, params, reference: str, episodes: int, seed: int, steps: int):
    """Observations (T, E, ...) the reference planner sees, with alive (T, E), s and v (T, E),
    its actions (T, E, 2) and whether the step collided (T, E): one episode per env, no auto-reset."""
    act = planners.for_env(reference, env, params)
    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    step = jax.vmap(env.step_env, in_axes=(None, 0, 0, None))

    def body(carry, _):
        obs, state, alive = carry
        action = jax.vmap(act)(obs)
        before = (obs, alive, state.ego.s, state.ego.v, action)
        obs, state, _, terminated, info = step(None, state, action, params)
        return (obs, state, alive & ~(terminated | info["truncated"])), before + (alive & info["collision"],)

    return jax.lax.scan(body, (obs, state, jnp.ones(episodes, bool)), None, length=steps)[1]


def probe(policy, obs):
    """Each action's value under the agent's measure and under the mean (..., n_actions), and the
    chosen action index (...)."""
    agent: DQN = policy.model
    z = agent.net.apply(policy.params, obs)  # (..., n_actions, n_quantiles)
    measure = losses.distribution_value(z, agent.cfg.value)
    return measure, z.mean(axis=-1), jnp.argmax(measure, axis=-1)


def plot(result: dict, path: pathlib.Path) -> None:
    import matplotlib  # here: the probe's JSON needs no plotting backend

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    actions = np.asarray(result["actions"])
    speeds = actions[:, 0]
    colours = plt.cm.viridis((speeds - speeds.min()) / max(np.ptp(speeds), 1e-6))
    eps = result["episodes"]
    fig, axes = plt.subplots(3, len(eps), figsize=(4 * len(eps), 9), squeeze=False, sharex="col")
    for j, ep in enumerate(eps):
        t = [row["t"] for row in ep["steps"]]
        for row_i, key, label in ((0, "measure", f"value ({result['value']})"), (1, "mean", "value (mean)")):
            vals = np.array([row[key] for row in ep["steps"]])
            for k in range(vals.shape[1]):
                axes[row_i, j].plot(t, vals[:, k], color=colours[k], lw=0.8, alpha=0.8)
            chosen = [row[key][row["chosen"]] for row in ep["steps"]]
            axes[row_i, j].plot(t, chosen, "k.", ms=5, label="chosen")
            axes[row_i, j].set_ylabel(label)
        axes[2, j].step(t, [speeds[row["chosen"]] for row in ep["steps"]], where="post", label="agent's choice v_f")
        axes[2, j].plot(t, [row["v"] for row in ep["steps"]], label=f"{result['reference']}'s speed")
        axes[2, j].set_xlabel("step (s)")
        axes[2, j].set_ylabel("m/s")
        axes[0, j].set_title(f"episode {j}" + (" (collision)" if ep["collision"] else ""))
    axes[0, 0].legend(loc="lower left", fontsize=7)
    axes[2, 0].legend(loc="lower left", fontsize=7)
    fig.suptitle(f"{result['agent']} on {result['scenario']}: each action's value along the "
                 f"{result['reference']} planner's episodes (colour: the action's final speed)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True, help="an exported DQN-family policy file")
    parser.add_argument("--scenario", default=None, help="default: the policy's own scene")
    parser.add_argument("--reference", default="aware", help=f"one of: {', '.join(planners.PLANNERS)}")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--difficulty", type=int, default=5)
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    try:
        check_writable(args.out)
        policy = load(args.policy)
        if not isinstance(policy.model, DQN):
            raise ValueError(f"{args.policy} is a {policy.agent!r} policy: the SAC family's files hold the actor "
                             "only, so there is no critic to probe; pass a DQN-family policy")
        scene = args.scenario or policy.scenario
        if scene not in SCENES:
            raise ValueError(f"unknown scenario {scene!r}; valid scenarios: {', '.join(SCENES)}")
        if scene != policy.scenario:
            raise ValueError(f"{args.policy} was trained on {policy.scenario!r}, not {scene!r}")
        if args.reference not in planners.PLANNERS:
            raise ValueError(f"unknown reference {args.reference!r}; valid: {', '.join(planners.PLANNERS)}")
        if args.episodes <= 0:
            raise ValueError(f"--episodes must be > 0, got {args.episodes}")
        env = make(scene)
        params = env.make_params(difficulty=args.difficulty)
        policy.check_obs_shape(env.observation_space(params).shape)
    except (ValueError, PolicyFileError) as e:
        parser.exit(2, f"error: {e}\n")
    obs, alive, s, v, ref_action, collided = jax.jit(reference_episodes, static_argnums=(0, 2, 3, 4, 5))(
        env, params, args.reference, args.episodes, args.seed, int(params.max_steps))
    measure, mean, chosen = jax.jit(lambda o: probe(policy, o))(obs)
    alive, s, v, collided = np.asarray(alive), np.asarray(s), np.asarray(v), np.asarray(collided)
    measure, mean, chosen, ref_action = (np.asarray(x) for x in (measure, mean, chosen, ref_action))
    episodes = []
    for e in range(args.episodes):
        steps = [{"t": t, "s": float(s[t, e]), "v": float(v[t, e]), "reference_action": ref_action[t, e].tolist(),
                  "measure": measure[t, e].tolist(), "mean": mean[t, e].tolist(), "chosen": int(chosen[t, e])}
                 for t in range(alive.shape[0]) if alive[t, e]]
        episodes.append({"steps": steps, "length": len(steps), "collision": bool(collided[:, e].any())})
    result = {"agent": policy.agent, "policy": str(args.policy), "scenario": scene, "value": policy.config.value,
              "reference": args.reference, "difficulty": args.difficulty, "seed": args.seed,
              "actions": np.asarray(policy.model.action_table).tolist(), "episodes": episodes}
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.out / f"values-{policy.agent}-{scene}"
    atomic_write(stem.with_suffix(".json"), json.dumps(result))
    plot(result, stem.with_suffix(".png"))
    for j, ep in enumerate(episodes):
        picks = [policy.model.action_table[row["chosen"]][0] for row in ep["steps"]]
        print(f"episode {j}: {len(ep['steps'])} steps, the agent's choice of v_f: "
              + " ".join(f"{float(x):.0f}" for x in picks))
    print(f"wrote {stem}.json and {stem}.png")
    return result


if __name__ == "__main__":
    main()
