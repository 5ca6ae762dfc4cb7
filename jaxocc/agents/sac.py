"""The SAC family — SAC, QR-SAC, CQR-SAC_pi, CQR-SAC_tau — as one algorithm with two parameters.

The actor is a tanh-squashed Gaussian over a in [-1, 1]^A, mapped linearly to the env's action
ranges (low, high); the critic is a pair of quantile critics Z_1, Z_2 (obs, a) -> N quantiles.

- `value` ("mean": QR-SAC; "q1": CQR-SAC, the paper; "cvar:ALPHA", "quantile:K") values a return
  distribution. It picks, per sample, which twin critic to trust (the one with the lower value,
  `losses.lower_critic`: SAC's twin minimum applied to whole distributions, as in QR-SAC), and it
  is what the actor maximises: actor loss = alpha log pi(a|s) - value(Z(s, a)), a ~ pi.
- `target`: "pi" bootstraps from the policy, r + gamma (Z(s', a') - alpha log pi(a'|s')) with
  a' ~ pi(s'); "tau" evaluates the trajectory, r + gamma Z(s', a) with the same action a. The tau
  target samples no action at s', so it has no entropy term: its critic is not a soft value, and
  the entropy enters only the actor loss (alpha is still tuned to the target entropy).
- `pi_action` (pi target only): "sampled", the paper's a' ~ pi(s') above; or "mean", a variant
  shown beside it: a' = the actor's deterministic action tanh(mean(s')), the one evaluation
  drives, and no entropy term, so the critic values the deterministic policy (not a soft value,
  as with the tau target) and its quantiles hold no sampling noise of the actor's.

With n_quantiles = 1 the agent is plain SAC: twin Q-values, their minimum and the squared loss.
The temperature alpha is tuned automatically to the target entropy `target_entropy_per_dim` x |A|
(default -|A|; log pi is measured in the squashed [-1, 1] space). Target critics follow by Polyak averaging. Before `warmup_steps`
env steps actions are uniform in [-1, 1]^A.
"""
from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxocc.agents import losses
from jaxocc.agents.networks import GaussianActor, TwinQuantileCritic


@struct.dataclass
class SACConfig:
    """Hyper-parameters of the SAC family (all static)."""

    value: str = struct.field(pytree_node=False, default="mean")
    target: str = struct.field(pytree_node=False, default="pi")
    pi_action: str = struct.field(pytree_node=False, default="sampled")  # or "mean" (see the module doc)
    n_quantiles: int = struct.field(pytree_node=False, default=32)
    gamma: float = struct.field(pytree_node=False, default=0.95)
    lr: float = struct.field(pytree_node=False, default=3e-4)  # actor, critics and temperature
    kappa: float = struct.field(pytree_node=False, default=1.0)
    polyak: float = struct.field(pytree_node=False, default=0.005)  # target critic step
    init_alpha: float = struct.field(pytree_node=False, default=0.1)
    target_entropy_per_dim: float = struct.field(pytree_node=False, default=-1.0)  # target entropy / |A|
    warmup_steps: int = struct.field(pytree_node=False, default=5_000)  # env steps of uniform actions
    features: int = struct.field(pytree_node=False, default=256)
    max_grad_norm: float = struct.field(pytree_node=False, default=10.0)
    # "separate": each twin critic has its own encoder; "shared": one encoder for both twins'
    # heads (networks.TwinQuantileCritic; fewer encoder passes per update, docs/speed.md)
    critic_encoder: str = struct.field(pytree_node=False, default="separate")

    def validate(self) -> "SACConfig":
        losses.check_settings(self.value, self.target, self.n_quantiles, self.gamma)
        for name in ("features", "init_alpha", "lr"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.critic_encoder not in ("separate", "shared"):
            raise ValueError(f"unknown critic_encoder {self.critic_encoder!r}; valid: separate, shared")
        if self.pi_action not in ("sampled", "mean"):
            raise ValueError(f"unknown pi_action {self.pi_action!r}; valid: sampled, mean")
        if self.pi_action == "mean" and self.target != "pi":
            raise ValueError("pi_action='mean' needs the pi target (the tau target bootstraps the stored action)")
        if not -1e3 < self.target_entropy_per_dim < 1e3:
            raise ValueError(f"target_entropy_per_dim must be a finite number, got {self.target_entropy_per_dim}")
        if self.warmup_steps < 0:
            raise ValueError(f"warmup_steps must be >= 0, got {self.warmup_steps}")
        if not 0.0 < self.polyak <= 1.0:
            raise ValueError(f"polyak must be in (0, 1], got {self.polyak}")
        return self


class SACState(NamedTuple):
    actor: Any
    critic: Any
    target_critic: Any
    log_alpha: jnp.ndarray
    actor_opt: Any
    critic_opt: Any
    alpha_opt: Any
    updates: jnp.ndarray  # int32


def squashed_sample(mean, log_std, key):
    """a = tanh(u), u ~ N(mean, std), reparameterised: (a, log pi(a)) with log pi summed over A."""
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    log_normal = -0.5 * ((u - mean) / jnp.exp(log_std)) ** 2 - log_std - 0.5 * jnp.log(2 * jnp.pi)
    log_det = 2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u))  # log(1 - tanh(u)^2), stable
    return jnp.tanh(u), jnp.sum(log_normal - log_det, axis=-1)


class SAC:
    """A SAC-family agent for actions in the box [low, high] (A,)."""

    def __init__(self, cfg: SACConfig, low, high):
        self.cfg = cfg.validate()
        self.low = jnp.asarray(low, jnp.float32)
        self.high = jnp.asarray(high, jnp.float32)
        if self.low.shape != self.high.shape or self.low.ndim != 1 or not bool(jnp.all(self.high > self.low)):
            raise ValueError(f"action bounds must be vectors with high > low, got {low} and {high}")
        self.action_dim = int(self.low.shape[0])
        self.target_entropy = cfg.target_entropy_per_dim * self.action_dim
        self.actor = GaussianActor(self.action_dim, cfg.features)
        self.critic = TwinQuantileCritic(cfg.n_quantiles, cfg.features, shared_encoder=cfg.critic_encoder == "shared")
        clip = optax.clip_by_global_norm(cfg.max_grad_norm)
        self.opt = optax.chain(clip, optax.adam(cfg.lr))

    # ---------------------------------------------------------------- acting
    def env_action(self, a):
        """[-1, 1]^A -> [low, high]."""
        return self.low + 0.5 * (a + 1.0) * (self.high - self.low)

    def act(self, actor_params, obs):
        """The deterministic policy: tanh of the Gaussian's mean, as an env action."""
        mean, _ = self.actor.apply(actor_params, obs)
        return self.env_action(jnp.tanh(mean))

    def policy_params(self, state: SACState):
        """The params `act` needs: the actor's."""
        return state.actor

    def example_action(self):
        return jnp.zeros((self.action_dim,), jnp.float32)

    def explore(self, state: SACState, obs, key, env_steps):
        k_pi, k_uniform = jax.random.split(key)
        a, _ = squashed_sample(*self.actor.apply(state.actor, obs), k_pi)
        uniform = jax.random.uniform(k_uniform, a.shape, minval=-1.0, maxval=1.0)
        return jnp.where(env_steps < self.cfg.warmup_steps, uniform, a)

    # ---------------------------------------------------------------- losses
    def _fit(self, z, target):
        """Critic regression of z (B, N) on target (B, N)."""
        if self.cfg.n_quantiles == 1:
            return losses.dqn_loss(z[:, 0], target[:, 0])
        return jnp.mean(jax.vmap(losses.quantile_huber_loss, in_axes=(0, 0, None))(z, target, self.cfg.kappa))

    def critic_loss(self, critic_params, state: SACState, batch, key):
        cfg = self.cfg
        alpha = jnp.exp(state.log_alpha)
        if cfg.target == "pi":
            mean, log_std = self.actor.apply(state.actor, batch["next_obs"])
            if cfg.pi_action == "mean":  # the deterministic policy, no entropy term
                a_next = jnp.tanh(mean)
            else:
                a_next, log_pi_next = squashed_sample(mean, log_std, key)
            next_z = losses.lower_critic(self.critic.apply(state.target_critic, batch["next_obs"], a_next), cfg.value)
            if cfg.pi_action == "sampled":
                next_z = losses.soft_next_value(next_z, alpha, log_pi_next)
        else:  # tau: the same action at s', no entropy term
            next_z = losses.lower_critic(
                self.critic.apply(state.target_critic, batch["next_obs"], batch["action"]), cfg.value)
        target = losses.td_target(batch["reward"], cfg.gamma, batch["terminated"], next_z)
        z = self.critic.apply(critic_params, batch["obs"], batch["action"])  # (2, B, N)
        return self._fit(z[0], target) + self._fit(z[1], target)

    def actor_loss(self, actor_params, state: SACState, obs, key):
        a, log_pi = squashed_sample(*self.actor.apply(actor_params, obs), key)
        z = losses.lower_critic(self.critic.apply(state.critic, obs, a), self.cfg.value)
        q = losses.distribution_value(z, self.cfg.value)
        return losses.sac_actor_loss(jnp.exp(state.log_alpha), log_pi, q), log_pi

    # ---------------------------------------------------------------- learning
    def init(self, key, obs) -> SACState:
        k_actor, k_critic = jax.random.split(key)
        a = jnp.zeros(obs.shape[:1] + (self.action_dim,))
        actor = self.actor.init(k_actor, obs)
        critic = self.critic.init(k_critic, obs, a)
        log_alpha = jnp.log(jnp.float32(self.cfg.init_alpha))
        return SACState(
            actor=actor, critic=critic, target_critic=critic, log_alpha=log_alpha,
            actor_opt=self.opt.init(actor), critic_opt=self.opt.init(critic),
            alpha_opt=self.opt.init(log_alpha), updates=jnp.int32(0),
        )

    def update(self, state: SACState, batch, key):
        """One critic, actor and temperature step, then the Polyak target step: (state, critic loss)."""
        k_critic, k_actor = jax.random.split(key)
        c_loss, grads = jax.value_and_grad(self.critic_loss)(state.critic, state, batch, k_critic)
        step, critic_opt = self.opt.update(grads, state.critic_opt)
        state = state._replace(critic=optax.apply_updates(state.critic, step), critic_opt=critic_opt)

        (_, log_pi), grads = jax.value_and_grad(self.actor_loss, has_aux=True)(
            state.actor, state, batch["obs"], k_actor)
        step, actor_opt = self.opt.update(grads, state.actor_opt)
        actor = optax.apply_updates(state.actor, step)

        grad = jax.grad(losses.sac_temperature_loss)(state.log_alpha, log_pi, self.target_entropy)
        step, alpha_opt = self.opt.update(grad, state.alpha_opt)
        log_alpha = optax.apply_updates(state.log_alpha, step)

        rho = self.cfg.polyak
        target = jax.tree.map(lambda t, p: (1.0 - rho) * t + rho * p, state.target_critic, state.critic)
        return SACState(actor, state.critic, target, log_alpha, actor_opt, state.critic_opt, alpha_opt,
                        state.updates + 1), c_loss
