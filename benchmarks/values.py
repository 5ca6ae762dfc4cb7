"""Why does an agent drive as it does? The value probe: every action's value along reference episodes.

    python -m benchmarks.values (--policy PATH | --run FOLDER) [--scenario S] [--reference aware]
        [--collisions [--search 256]] [--episodes 4] [--seed 0] [--difficulty 5] [--holds]
        [--out benchmarks/results/values]

Rolls out the reference (default: the aware planner; `agent`: the probed agent itself, greedy, as
it is evaluated) for `--episodes` episodes of the agent's scene in JAX (deterministic, no
auto-reset); with `--collisions`, the first `--episodes` of `--search` episodes that end in a
collision (where a claim fails, the episodes to look at). At every step it asks the agent
for its return distribution (its quantiles) of a set of actions: each action's value under the
agent's own measure (mean, q_1, CVaR, ...: its config's `value`) and under the mean, and the
action it would choose. A DQN-family agent: every action of its 18-action trajectory grid. A
SAC-family agent: its actor's action and the grid's six final speeds at the actor's lateral
offset, valued by its twin critic (the lower one under its measure, as it trains), and with them
the temperature alpha and, per step, the actor's std (in its pre-tanh space) and E[log pi] (so
-alpha E[log pi], the soft value's entropy term per step, beside the rewards). `--holds` adds, per step
and probed action, the discounted return of holding that action from the step on (the env's own
continuation, at the agent's gamma): what a trajectory (tau) target converges to. `--policy` reads
an exported policy (DQN family: a policy file holds no critic); `--run` a training run's folder
(`run.json` and `checkpoint.msgpack`, any agent; seed 0 of the run).

Writes OUT/values-AGENT-SCENE[-REFERENCE][-collisions].json (the reference's name where it is
not aware; per episode: its index among the episodes rolled out, the step it collided at, and per
step the ego's s and speed, the reference's action, the actions probed, both values of each, the
agent's choice) and the same name .png (per episode: each action's value under the agent's
measure and under the mean against time, coloured by the action's final speed, and the chosen
speed beside the reference's).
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
from jaxocc.agents.registry import SPEED_FRACTIONS
from jaxocc.agents.sac import squashed_sample
from jaxocc.files import atomic_write, check_writable
from jaxocc.sim import rollout
from jaxocc.sim.env import make
from jaxocc.sim.scenes import SCENES
from jaxocc.training.checkpoints import CheckpointError, load_checkpoint
from jaxocc.training.config import config_of_record
from jaxocc.training.run import Run

DEFAULT_OUT = pathlib.Path("benchmarks/results/values")


REFERENCES = tuple(planners.PLANNERS) + ("agent",)


def reference_episodes(env, params, act, episodes: int, seed: int, steps: int, with_states: bool = False):
    """Observations (T, E, ...) the reference `act` (obs -> action (2,)) sees, with alive (T, E),
    s and v (T, E), its actions (T, E, 2), whether the step collided (T, E) and, with
    `with_states`, the env states (T, E) (else None): one episode per env, no auto-reset."""
    def record(obs, state, action, alive, info):
        return (obs, alive, state.ego.s, state.ego.v, action, alive & info["collision"],
                state if with_states else None)

    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    return rollout.episodes(env, params, act, keys, steps, record)[1]


def hold_returns(env, params, states, actions, gamma: float, steps: int):
    """The discounted return (B, K) of holding each action of `actions` (B, K, 2) from each of
    `states` (B) for up to `steps` steps (the env's step without a key, no auto-reset): the value
    a trajectory (tau) target, Z(s, a) = r + gamma Z(s', a), has at its fixed point."""
    def one(state, action):
        def body(carry, _):
            s, total, discount, alive = carry
            _, s, r, done, _ = env.step_env(None, s, action, params)
            return (s, total + alive * discount * r, discount * gamma, alive * (1.0 - done)), None
        (_, total, _, _), _ = jax.lax.scan(body, (state, 0.0, 1.0, 1.0), None, length=steps)
        return total
    return jax.vmap(jax.vmap(one, in_axes=(None, 0)), in_axes=(0, 0))(states, actions)


class Probed:
    """An agent to probe: its name, scene, value measure, a probe(obs) function, the params of its
    `model.act` and, for the SAC family, `temperature` (alpha) and `actor_stats(obs)` (`sac_actor_stats`)."""

    def __init__(self, name, scenario, value, fn, model, params, temperature=None, actor_stats=None):
        self.name, self.scenario, self.value, self.fn = name, scenario, value, fn
        self.model, self.params = model, params
        self.temperature, self.actor_stats = temperature, actor_stats

    def act(self, obs):
        """The agent's own choice for one observation: the action (2,) it drives in evaluation."""
        return self.model.act(self.params, obs[None])[0]


def dqn_probe(agent: DQN, params):
    """obs (..., *shape) -> (actions (..., 18, 2), measure, mean (..., 18), chosen index (...))."""
    def fn(obs):
        z = agent.net.apply(params, obs)  # (..., n_actions, n_quantiles)
        measure = losses.distribution_value(z, agent.cfg.value)
        actions = jnp.broadcast_to(agent.action_table, measure.shape + (2,))
        return actions, measure, z.mean(axis=-1), jnp.argmax(measure, axis=-1)
    return fn


def sac_probe(agent, state, v_lim: float):
    """obs (B, *shape) -> (actions (B, 7, 2), measure, mean (B, 7), chosen (B,) = 0): the actor's
    action, then the grid's final speeds at its lateral offset."""
    def fn(obs):
        mean_u, _ = agent.actor.apply(state.actor, obs)
        a = jnp.tanh(mean_u)  # (B, 2) in [-1, 1]
        v_f = jnp.asarray(SPEED_FRACTIONS, jnp.float32) * v_lim
        v_u = jnp.clip(2.0 * (v_f - agent.low[0]) / (agent.high[0] - agent.low[0]) - 1.0, -1.0, 1.0)
        alt = jnp.stack([jnp.broadcast_to(v_u, a.shape[:1] + v_u.shape),
                         jnp.broadcast_to(a[:, 1:2], a.shape[:1] + v_u.shape)], axis=-1)
        cand = jnp.concatenate([a[:, None], alt], axis=1)  # (B, K, 2)

        def value_of(u):  # u (B, 2) -> the lower twin's quantiles (B, N)
            return losses.lower_critic(agent.critic.apply(state.critic, obs, u), agent.cfg.value)

        z = jax.vmap(value_of, in_axes=1, out_axes=1)(cand)  # (B, K, N)
        measure = losses.distribution_value(z, agent.cfg.value)
        return agent.env_action(cand), measure, z.mean(axis=-1), jnp.zeros(a.shape[:1], jnp.int32)
    return fn


def sac_actor_stats(agent, state, samples: int = 16):
    """obs (B, *shape) -> (the actor's std in its pre-tanh space (B, 2), E[log pi(a|s)] (B,)), the
    latter the mean over `samples` of its squashed samples (fixed keys): -alpha times it is the soft
    value's entropy term per step."""
    def fn(obs):
        mean, log_std = agent.actor.apply(state.actor, obs)
        keys = jax.random.split(jax.random.PRNGKey(0), samples)
        return jnp.exp(log_std), jnp.mean(jax.vmap(lambda k: squashed_sample(mean, log_std, k)[1])(keys), axis=0)
    return fn


def from_policy(path):
    """(the agent of exported policy `path`, the policy)."""
    policy = load(path)
    if not isinstance(policy.model, DQN):
        raise ValueError(f"{path} is a {policy.agent!r} policy: the SAC family's files hold the actor only, "
                         "so there is no critic to probe; pass its training run's folder with --run")
    return Probed(policy.agent, policy.scenario, policy.config.value, dqn_probe(policy.model, policy.params),
                  policy.model, policy.params), policy


def from_run(folder: pathlib.Path):
    """(the agent of training run `folder` (seed 0), from its run.json and checkpoint; None)."""
    try:
        record = json.loads((folder / "run.json").read_text())
        saved = record["config"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{folder} is not a training run's folder (no readable run.json: {e})") from None
    cfg = config_of_record(saved, record.get("loop"))  # the loop it trained with, whatever today's defaults
    run = Run(cfg)
    ts, _ = load_checkpoint(folder / "checkpoint.msgpack", run)
    state = jax.tree.map(lambda x: x[0], ts.agent)
    if isinstance(run.agent, DQN):
        fn = dqn_probe(run.agent, state.params)
    else:
        fn = sac_probe(run.agent, state, float(run.env_params.layout.road.speed_limit))
        return Probed(cfg.agent, cfg.scenario, run.agent.cfg.value, fn, run.agent, run.agent.policy_params(state),
                      float(jnp.exp(state.log_alpha)), sac_actor_stats(run.agent, state)), None
    return Probed(cfg.agent, cfg.scenario, run.agent.cfg.value, fn, run.agent, run.agent.policy_params(state)), None


def plot(result: dict, path: pathlib.Path) -> None:
    import matplotlib  # here: the probe's JSON needs no plotting backend

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    eps = result["episodes"]
    all_speeds = np.array([a[0] for ep in eps for row in ep["steps"] for a in row["actions"]])
    lo, span = all_speeds.min(), max(np.ptp(all_speeds), 1e-6)
    fig, axes = plt.subplots(3, len(eps), figsize=(4 * len(eps), 9), squeeze=False, sharex="col")
    for j, ep in enumerate(eps):
        t = [row["t"] for row in ep["steps"]]
        for row_i, key, label in ((0, "measure", f"value ({result['value']})"), (1, "mean", "value (mean)")):
            vals = np.array([row[key] for row in ep["steps"]])
            speeds = np.array([[a[0] for a in row["actions"]] for row in ep["steps"]])
            for k in range(vals.shape[1]):
                axes[row_i, j].plot(t, vals[:, k], color=plt.cm.viridis((np.median(speeds[:, k]) - lo) / span),
                                    lw=0.8, alpha=0.8)
            chosen = [row[key][row["chosen"]] for row in ep["steps"]]
            axes[row_i, j].plot(t, chosen, "k.", ms=5, label="chosen")
            axes[row_i, j].set_ylabel(label)
        axes[2, j].step(t, [row["actions"][row["chosen"]][0] for row in ep["steps"]], where="post",
                        label="agent's choice v_f")
        axes[2, j].plot(t, [row["v"] for row in ep["steps"]], label=f"{result['reference']}'s speed")
        axes[2, j].set_xlabel("step (s)")
        axes[2, j].set_ylabel("m/s")
        axes[0, j].set_title(f"episode {ep.get('index', j)}"
                             + (f" (collision at step {ep['collision_step']})" if ep["collision"] else ""))
    axes[0, 0].legend(loc="lower left", fontsize=7)
    axes[2, 0].legend(loc="lower left", fontsize=7)
    who = "agent's own" if result["reference"] == "agent" else f"{result['reference']} planner's"
    fig.suptitle(f"{result['agent']} on {result['scenario']}: each action's value along the {who} "
                 + ("collision " if result.get("only_collisions") else "")
                 + "episodes (colour: the action's final speed)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def output_stem(out: pathlib.Path, agent: str, scene: str, reference: str, collisions: bool) -> pathlib.Path:
    """OUT/values-AGENT-SCENE[-REFERENCE][-collisions]: the aware reference keeps the plain name."""
    parts = [f"values-{agent}-{scene}"] + ([reference] if reference != "aware" else []) \
        + (["collisions"] if collisions else [])
    return out / "-".join(parts)


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--policy", help="an exported DQN-family policy file")
    source.add_argument("--run", type=pathlib.Path, help="a training run's folder (run.json, checkpoint.msgpack)")
    parser.add_argument("--scenario", default=None, help="default: the agent's own scene")
    parser.add_argument("--reference", default="aware",
                        help=f"who drives: one of {', '.join(REFERENCES)} (agent: the probed agent, greedy)")
    parser.add_argument("--collisions", action="store_true",
                        help="only episodes that end in a collision, the first --episodes of --search")
    parser.add_argument("--search", type=int, default=256, help="episodes rolled out to find --collisions ones")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--difficulty", type=int, default=5)
    parser.add_argument("--holds", action="store_true",
                        help="also each probed action's return when held from the step on (hold_returns)")
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    try:
        check_writable(args.out)
        if args.reference not in REFERENCES:
            raise ValueError(f"unknown reference {args.reference!r}; valid: {', '.join(REFERENCES)}")
        if args.episodes <= 0:
            raise ValueError(f"--episodes must be > 0, got {args.episodes}")
        if args.collisions and args.search < args.episodes:
            raise ValueError(f"--search ({args.search}) must be at least --episodes ({args.episodes})")
        agent, policy = from_policy(args.policy) if args.policy else from_run(args.run)
        scene = args.scenario or agent.scenario
        if scene not in SCENES:
            raise ValueError(f"unknown scenario {scene!r}; valid scenarios: {', '.join(SCENES)}")
        if scene != agent.scenario:
            raise ValueError(f"{args.policy or args.run} was trained on {agent.scenario!r}, not {scene!r}")
        env = make(scene)
        params = env.make_params(difficulty=args.difficulty)
        if policy is not None:
            policy.check_obs_shape(env.observation_space(params).shape)
    except (ValueError, PolicyFileError, CheckpointError) as e:
        parser.exit(2, f"error: {e}\n")
    act = agent.act if args.reference == "agent" else planners.for_env(args.reference, env, params)
    rolled = args.search if args.collisions else args.episodes
    obs, alive, s, v, ref_action, collided, states = jax.jit(reference_episodes, static_argnums=(0, 2, 3, 4, 5, 6))(
        env, params, act, rolled, args.seed, int(params.max_steps), args.holds)
    alive, s, v, collided, ref_action = (np.asarray(x) for x in (alive, s, v, collided, ref_action))
    chosen_eps = np.flatnonzero(collided.any(axis=0))[:args.episodes] if args.collisions else np.arange(rolled)
    obs = obs[:, chosen_eps]
    flat = obs.reshape((-1,) + obs.shape[2:])
    actions, measure, mean, chosen = (np.asarray(x).reshape(obs.shape[:2] + np.shape(x)[1:])
                                      for x in jax.jit(agent.fn)(flat))
    held = None
    if args.holds:
        flat_states = jax.tree.map(  # an explicit size: a leaf may be empty (the curve has no pedestrians)
            lambda x: x[:, chosen_eps].reshape((x.shape[0] * len(chosen_eps),) + x.shape[2:]), states)
        held = np.asarray(jax.jit(hold_returns, static_argnums=(0, 4, 5))(
            env, params, flat_states, actions.reshape((-1,) + actions.shape[2:]), float(agent.model.cfg.gamma),
            int(params.max_steps))).reshape(actions.shape[:3])
    spread = log_pi = None
    if agent.actor_stats is not None:
        spread, log_pi = (np.asarray(x).reshape(obs.shape[:2] + np.shape(x)[1:])
                          for x in jax.jit(agent.actor_stats)(flat))
    episodes = []
    for j, e in enumerate(chosen_eps):
        steps = [{"t": t, "s": float(s[t, e]), "v": float(v[t, e]), "reference_action": ref_action[t, e].tolist(),
                  "actions": actions[t, j].tolist(), "measure": measure[t, j].tolist(), "mean": mean[t, j].tolist(),
                  "chosen": int(chosen[t, j]), **({} if held is None else {"hold": held[t, j].tolist()}),
                  **({} if spread is None else {"actor_std": spread[t, j].tolist(), "log_pi": float(log_pi[t, j])})}
                 for t in range(alive.shape[0]) if alive[t, e]]
        hit = np.flatnonzero(collided[:, e])
        episodes.append({"index": int(e), "steps": steps, "length": len(steps), "collision": bool(hit.size),
                         "collision_step": int(hit[0]) if hit.size else None})
    result = {"agent": agent.name, "source": str(args.policy or args.run), "scenario": scene, "value": agent.value,
              "reference": args.reference, "difficulty": args.difficulty, "seed": args.seed,
              **({} if agent.temperature is None else {"alpha": agent.temperature}),
              "rolled_out": rolled, "collided": int(collided.any(axis=0).sum()), "only_collisions": args.collisions,
              "episodes": episodes}
    args.out.mkdir(parents=True, exist_ok=True)
    stem = output_stem(args.out, agent.name, scene, args.reference, args.collisions)
    atomic_write(stem.with_suffix(".json"), json.dumps(result))
    if agent.temperature is not None and episodes:
        std = np.mean([row["actor_std"] for ep in episodes for row in ep["steps"]], axis=0)
        log_pi_mean = np.mean([row["log_pi"] for ep in episodes for row in ep["steps"]])
        print(f"the SAC temperature alpha = {agent.temperature:.4g}; the actor's std (pre-tanh, mean over "
              f"the probed steps): speed {std[0]:.3f}, lateral {std[1]:.3f}; E[log pi] {log_pi_mean:.3f}, so the "
              f"soft value's entropy term -alpha log pi is {-agent.temperature * log_pi_mean:+.3f} per step "
              f"(a standing ego earns 1)")
    if held is not None and episodes:
        rows = [row for ep in episodes for row in ep["steps"]]
        print("each probed action held from each probed step (the tau target's fixed point), the median over "
              "the steps of its return held / the critic's mean / its measure:")
        for k, action in enumerate(rows[0]["actions"]):
            med = [np.median([row[key][k] for row in rows]) for key in ("hold", "mean", "measure")]
            if agent.actor_stats is None:  # the DQN family: a fixed grid
                label = f"v_f {action[0]:.1f}, l_f {action[1]:+.2f}"
            else:  # the SAC family: its actor's action, then the grid's speeds at its offset
                label = "the actor's action" if k == 0 else f"v_f {action[0]:.1f}"
            print(f"  {label}: {med[0]:.1f} / {med[1]:.1f} / {med[2]:.1f}")
    if args.collisions:
        print(f"{result['collided']} of {rolled} episodes ({args.reference} driving) ended in a collision")
    if episodes:
        plot(result, stem.with_suffix(".png"))
    for ep in episodes:
        picks = [row["actions"][row["chosen"]][0] for row in ep["steps"]]
        crash = f", collided at step {ep['collision_step']}" if ep["collision"] else ""
        print(f"episode {ep['index']}: {len(ep['steps'])} steps{crash}, the agent's choice of v_f: "
              + " ".join(f"{float(x):.0f}" for x in picks))
    print(f"wrote {stem}.json" + (f" and {stem}.png" if episodes else " (no episode to plot)"))
    return result


if __name__ == "__main__":
    main()
