"""The DQN family — DQN, QR-DQN, CQR-DQN_pi, CQR-DQN_tau — as one algorithm, compiled end to end.

One implementation with two parameters (see `jaxocc.losses`):

- `value`: how a return distribution is valued, both to act greedily and to pick the bootstrap
  action: "mean" (QR-DQN), "q1" (CQR-DQN, the paper), "cvar:ALPHA", "quantile:K";
- `target`: "pi" bootstraps from the greedy action at s', "tau" from the same action a.

With n_quantiles = 1 the agent is plain DQN: one Q-value per action and the squared TD loss.

The loop, PureJaxRL style: `num_envs` auto-reset envs act epsilon-greedily (epsilon annealed
linearly), transitions go to a replay buffer inside jit, and every vector step makes
`updates_per_step` gradient updates on uniform minibatches; the target network is copied every
`target_period` updates. `train_chunk` runs `chunk` vector steps in one `lax.scan`; a Python loop
between chunks does logging (and, in the CLI, checkpoints).
"""
from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxocc import buffer as replay
from jaxocc import losses
from jaxocc.networks import DiscreteQuantileNetwork
from jaxocc.wrappers import AutoReset


@struct.dataclass
class DQNConfig:
    """Hyper-parameters (all static)."""

    value: str = struct.field(pytree_node=False, default="mean")
    target: str = struct.field(pytree_node=False, default="pi")
    n_quantiles: int = struct.field(pytree_node=False, default=32)
    gamma: float = struct.field(pytree_node=False, default=0.95)
    lr: float = struct.field(pytree_node=False, default=5e-4)
    kappa: float = struct.field(pytree_node=False, default=1.0)
    num_envs: int = struct.field(pytree_node=False, default=16)
    batch_size: int = struct.field(pytree_node=False, default=64)
    buffer_size: int = struct.field(pytree_node=False, default=50_000)
    learning_starts: int = struct.field(pytree_node=False, default=1_000)  # env steps
    updates_per_step: int = struct.field(pytree_node=False, default=1)  # per vector step
    target_period: int = struct.field(pytree_node=False, default=250)  # updates
    eps_start: float = struct.field(pytree_node=False, default=1.0)
    eps_end: float = struct.field(pytree_node=False, default=0.05)
    eps_decay_steps: int = struct.field(pytree_node=False, default=20_000)  # env steps
    features: int = struct.field(pytree_node=False, default=256)
    max_grad_norm: float = struct.field(pytree_node=False, default=10.0)

    def validate(self) -> "DQNConfig":
        losses.value_weights(self.value, self.n_quantiles)  # raises on a bad value
        if self.target not in ("pi", "tau"):
            raise ValueError(f"unknown target {self.target!r}; valid targets: pi, tau")
        for name in ("n_quantiles", "num_envs", "batch_size", "buffer_size", "updates_per_step",
                     "target_period", "eps_decay_steps"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.batch_size > self.buffer_size:
            raise ValueError(f"batch_size {self.batch_size} is larger than the buffer ({self.buffer_size})")
        return self


class TrainState(NamedTuple):
    params: Any
    target_params: Any
    opt_state: Any
    buffer: replay.Buffer
    env_state: Any
    obs: jnp.ndarray
    key: jnp.ndarray
    env_steps: jnp.ndarray  # int32
    updates: jnp.ndarray  # int32
    episode_return: jnp.ndarray  # (num_envs,) running undiscounted return


class DQN:
    """The DQN-family agent for `env` (gymnax-style, `n_actions` discrete actions).

    `action_table` (n_actions, ...) maps an action index to the env's action (None: the index).
    `params_at(env_steps)` gives the env params for the curriculum (default: fixed).
    """

    def __init__(self, env, env_params, cfg: DQNConfig, n_actions: int, action_table=None,
                 params_at: Callable | None = None):
        self.cfg = cfg.validate()
        self.env = AutoReset(env)
        self.env_params = env_params
        self.n_actions = n_actions
        self.action_table = None if action_table is None else jnp.asarray(action_table)
        self.params_at = params_at or (lambda steps: env_params)
        self.net = DiscreteQuantileNetwork(n_actions, cfg.n_quantiles, cfg.features)
        self.opt = optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(cfg.lr))

    # ---------------------------------------------------------------- acting
    def values(self, params, obs):
        """Scalar value (..., n_actions) of each action under cfg.value."""
        return losses.distribution_value(self.net.apply(params, obs), self.cfg.value)

    def greedy(self, params, obs):
        return jnp.argmax(self.values(params, obs), axis=-1)

    # ---------------------------------------------------------------- learning
    def loss(self, params, target_params, batch):
        cfg = self.cfg
        z = losses.gather_action(self.net.apply(params, batch["obs"]), batch["action"])  # (B, N)
        next_z = self.net.apply(target_params, batch["next_obs"])  # (B, A, N)
        a_next = losses.next_action(next_z, batch["action"], cfg.value, cfg.target)
        target = losses.td_target(batch["reward"], cfg.gamma, batch["terminated"],
                                  losses.gather_action(next_z, a_next))
        if cfg.n_quantiles == 1:
            return losses.dqn_loss(z[:, 0], target[:, 0])
        return jnp.mean(jax.vmap(losses.quantile_huber_loss, in_axes=(0, 0, None))(z, target, cfg.kappa))

    def init(self, key) -> TrainState:
        cfg = self.cfg
        k_net, k_env, key = jax.random.split(key, 3)
        keys = jax.random.split(k_env, cfg.num_envs)
        obs, env_state = jax.vmap(self.env.reset, in_axes=(0, None))(keys, self.params_at(0))
        params = self.net.init(k_net, obs[:1])
        example = {
            "obs": obs[0], "next_obs": obs[0], "action": jnp.int32(0),
            "reward": jnp.float32(0.0), "terminated": jnp.bool_(False),
        }
        return TrainState(
            params=params, target_params=params, opt_state=self.opt.init(params),
            buffer=replay.init(example, cfg.buffer_size), env_state=env_state, obs=obs, key=key,
            env_steps=jnp.int32(0), updates=jnp.int32(0),
            episode_return=jnp.zeros(cfg.num_envs),
        )

    def epsilon(self, env_steps):
        cfg = self.cfg
        frac = jnp.clip(env_steps / cfg.eps_decay_steps, 0.0, 1.0)
        return cfg.eps_start + frac * (cfg.eps_end - cfg.eps_start)

    def _vector_step(self, ts: TrainState, _):
        cfg = self.cfg
        key, k_explore, k_rand, k_env, k_update = jax.random.split(ts.key, 5)
        n = cfg.num_envs
        explore = jax.random.uniform(k_explore, (n,)) < self.epsilon(ts.env_steps)
        action = jnp.where(explore, jax.random.randint(k_rand, (n,), 0, self.n_actions),
                           self.greedy(ts.params, ts.obs))
        env_action = action if self.action_table is None else self.action_table[action]
        params = self.params_at(ts.env_steps)
        obs, env_state, reward, done, info = jax.vmap(self.env.step, in_axes=(0, 0, 0, None))(
            jax.random.split(k_env, n), ts.env_state, env_action, params
        )
        buffer = replay.add(ts.buffer, {
            "obs": ts.obs, "next_obs": info["final_obs"], "action": action,
            "reward": reward, "terminated": info["terminated"],
        })
        env_steps = ts.env_steps + n
        ret = ts.episode_return + reward

        def update(carry, k):
            params, opt_state, updates, target_params = carry
            batch = replay.sample(buffer, k, cfg.batch_size)
            loss, grads = jax.value_and_grad(self.loss)(params, target_params, batch)
            step, opt_state = self.opt.update(grads, opt_state)
            params = optax.apply_updates(params, step)
            updates = updates + 1
            target_params = jax.tree.map(
                lambda t, p: jnp.where(updates % cfg.target_period == 0, p, t), target_params, params
            )
            return (params, opt_state, updates, target_params), loss

        def learn(args):
            return jax.lax.scan(update, args, jax.random.split(k_update, cfg.updates_per_step))

        def wait(args):
            return args, jnp.zeros(cfg.updates_per_step)

        (p, o, u, t), loss = jax.lax.cond(
            env_steps >= cfg.learning_starts, learn, wait,
            (ts.params, ts.opt_state, ts.updates, ts.target_params),
        )
        metrics = {
            "episodes": jnp.sum(done),
            "return_sum": jnp.sum(jnp.where(done, ret, 0.0)),
            "collisions": jnp.sum(info["collision"]),
            "loss": jnp.mean(loss),
        }
        ts = TrainState(
            params=p, target_params=t, opt_state=o, buffer=buffer, env_state=env_state, obs=obs,
            key=key, env_steps=env_steps, updates=u, episode_return=jnp.where(done, 0.0, ret),
        )
        return ts, metrics

    def train_chunk(self, ts: TrainState, chunk: int):
        """`chunk` vector steps in one lax.scan: (ts, metrics summed over the chunk)."""
        ts, metrics = jax.lax.scan(self._vector_step, ts, None, length=chunk)
        return ts, jax.tree.map(jnp.sum, metrics)


# The paper's DQN-family agents: name -> the DQNConfig fields that make it.
AGENTS = {
    "dqn": dict(n_quantiles=1, value="mean", target="pi"),
    "qr-dqn": dict(value="mean", target="pi"),
    "cqr-dqn-pi": dict(value="q1", target="pi"),
    "cqr-dqn-tau": dict(value="q1", target="tau"),
}


def agent_config(name: str, **overrides) -> DQNConfig:
    """The DQNConfig of agent `name` with other fields overridden; raises ValueError on an unknown
    name (listing the valid ones) or on an override of a field that defines the agent."""
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; valid DQN-family agents: {', '.join(AGENTS)}")
    for field, value in AGENTS[name].items():
        if field in overrides and overrides[field] != value:
            raise ValueError(f"agent {name!r} has {field}={value!r}; got {overrides[field]!r}")
    return DQNConfig(**{**overrides, **AGENTS[name]}).validate()
