"""The DQN family — DQN, QR-DQN, CQR-DQN_pi, CQR-DQN_tau — as one algorithm with two parameters.

- `value`: how a return distribution is valued, both to act greedily and to pick the bootstrap
  action (see `jaxocc.agents.losses`): "mean" (QR-DQN), "q1" (CQR-DQN, the paper), "cvar:ALPHA",
  "quantile:K";
- `target`: "pi" bootstraps from the greedy action at s', "tau" from the same action a
  (trajectory evaluation, Z(s, a) = r + gamma Z(s', a)).

With n_quantiles = 1 the agent is plain DQN: one Q-value per action and the squared TD loss.
Acting is epsilon-greedy with epsilon annealed linearly over env steps; the target network is
copied every `target_period` updates. The collection and replay loop is `jaxocc.training.loop.Loop`.
"""
from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxocc.agents import losses
from jaxocc.agents.networks import DiscreteQuantileNetwork, sort_quantiles


@struct.dataclass
class DQNConfig:
    """Hyper-parameters of the DQN family (all static)."""

    value: str = struct.field(pytree_node=False, default="mean")
    target: str = struct.field(pytree_node=False, default="pi")
    n_quantiles: int = struct.field(pytree_node=False, default=32)
    gamma: float = struct.field(pytree_node=False, default=0.95)
    lr: float = struct.field(pytree_node=False, default=5e-4)
    kappa: float = struct.field(pytree_node=False, default=1.0)
    target_period: int = struct.field(pytree_node=False, default=250)  # updates
    eps_start: float = struct.field(pytree_node=False, default=1.0)
    eps_end: float = struct.field(pytree_node=False, default=0.05)
    eps_decay_steps: int = struct.field(pytree_node=False, default=20_000)  # env steps
    features: int = struct.field(pytree_node=False, default=256)
    max_grad_norm: float = struct.field(pytree_node=False, default=10.0)

    def validate(self) -> "DQNConfig":
        losses.check_settings(self.value, self.target, self.n_quantiles, self.gamma)
        for name in ("target_period", "eps_decay_steps", "features"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        return self


class DQNState(NamedTuple):
    params: Any
    target_params: Any
    opt_state: Any
    updates: jnp.ndarray  # int32


class DQN:
    """A DQN-family agent with `n_actions` discrete actions.

    `action_table` (n_actions, ...) maps an action index to the env's action (None: the index).
    """

    def __init__(self, cfg: DQNConfig, n_actions: int, action_table=None):
        self.cfg = cfg.validate()
        self.n_actions = n_actions
        self.action_table = None if action_table is None else jnp.asarray(action_table, jnp.float32)
        if self.action_table is not None and self.action_table.shape[0] != n_actions:
            raise ValueError(f"action_table has {self.action_table.shape[0]} rows for {n_actions} actions")
        self.net = DiscreteQuantileNetwork(n_actions, cfg.n_quantiles, cfg.features)
        self.opt = optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(cfg.lr))

    # ---------------------------------------------------------------- acting
    def values(self, params, obs):
        """Scalar value (..., n_actions) of each action under cfg.value."""
        return losses.distribution_value(self.net.apply(params, obs), self.cfg.value)

    def greedy(self, params, obs):
        return jnp.argmax(self.values(params, obs), axis=-1)

    def act(self, params, obs):
        """The deterministic policy: the env action of the greedy action."""
        return self.env_action(self.greedy(params, obs))

    def policy_params(self, state: DQNState):
        """The params `act` needs."""
        return state.params

    def env_action(self, action):
        return action if self.action_table is None else self.action_table[action]

    def example_action(self):
        return jnp.int32(0)

    def epsilon(self, env_steps):
        cfg = self.cfg
        frac = jnp.clip(env_steps / cfg.eps_decay_steps, 0.0, 1.0)
        return cfg.eps_start + frac * (cfg.eps_end - cfg.eps_start)

    def explore(self, state: DQNState, obs, key, env_steps):
        """Epsilon-greedy actions (n,) for a batch of observations."""
        k_explore, k_rand = jax.random.split(key)
        n = obs.shape[0]
        explore = jax.random.uniform(k_explore, (n,)) < self.epsilon(env_steps)
        return jnp.where(explore, jax.random.randint(k_rand, (n,), 0, self.n_actions),
                         self.greedy(state.params, obs))

    # ---------------------------------------------------------------- learning
    def loss(self, params, target_params, batch):
        cfg = self.cfg
        # Sorting commutes with taking an action's row: sort only the taken actions' quantiles.
        z = sort_quantiles(losses.gather_action(self.net.apply(params, batch["obs"], sort=False), batch["action"]))
        next_z = self.net.apply(target_params, batch["next_obs"])  # (B, A, N)
        a_next = losses.next_action(next_z, batch["action"], cfg.value, cfg.target)
        target = losses.td_target(batch["reward"], cfg.gamma, batch["terminated"],
                                  losses.gather_action(next_z, a_next))
        if cfg.n_quantiles == 1:
            return losses.dqn_loss(z[:, 0], target[:, 0])
        return jnp.mean(jax.vmap(losses.quantile_huber_loss, in_axes=(0, 0, None))(z, target, cfg.kappa))

    def init(self, key, obs) -> DQNState:
        params = self.net.init(key, obs)
        return DQNState(params=params, target_params=params, opt_state=self.opt.init(params),
                        updates=jnp.int32(0))

    def update(self, state: DQNState, batch, key):
        del key
        loss, grads = jax.value_and_grad(self.loss)(state.params, state.target_params, batch)
        step, opt_state = self.opt.update(grads, state.opt_state)
        params = optax.apply_updates(state.params, step)
        updates = state.updates + 1
        copy = updates % self.cfg.target_period == 0
        target_params = jax.tree.map(lambda t, p: jnp.where(copy, p, t), state.target_params, params)
        return DQNState(params, target_params, opt_state, updates), loss
