"""Losses and targets of the paper's agents, as small pure functions (rlax style).

Quantiles are at the midpoints tau_i = (2i - 1) / (2N), i = 1..N (Dabney et al. 2018). A return
distribution is a vector (..., N) of quantile values, sorted ascending by the networks that make
them, so q_1 = z[..., 0] is the lowest.

The value of a distribution is named by a spec string, used both to choose or optimise actions
and to build targets:

- "mean": the mean of the quantiles (QR-DQN, QR-SAC);
- "q1": the first, lowest quantile (the paper's CQR- agents);
- "cvar:ALPHA": conditional value at risk, the mean of the lowest ALPHA of the distribution
  (0 < ALPHA <= 1; "cvar:1" is the mean);
- "quantile:K": the K-th quantile, 1 <= K <= N ("quantile:1" is q1).
"""
from __future__ import annotations

import chex
import jax
import jax.numpy as jnp

VALUE_SPECS = ("mean", "q1", "cvar:ALPHA", "quantile:K")


def quantile_midpoints(n: int) -> jnp.ndarray:
    """tau_i = (2i - 1) / (2n) for i = 1..n, shape (n,)."""
    if n <= 0:
        raise ValueError(f"the number of quantiles must be > 0, got {n}")
    return (2 * jnp.arange(1, n + 1) - 1) / (2.0 * n)


def value_weights(spec: str, n: int) -> jnp.ndarray:
    """Weights w (n,) with value(z) = z @ w for the value named `spec` (see the module doc)."""
    if spec == "mean":
        return jnp.full((n,), 1.0 / n)
    if spec == "q1":
        return jnp.zeros((n,)).at[0].set(1.0)
    kind, _, arg = spec.partition(":")
    if kind == "cvar" and arg:
        try:
            alpha = float(arg)
        except ValueError:
            alpha = float("nan")
        if not 0.0 < alpha <= 1.0:
            raise ValueError(f"cvar level must be in (0, 1], got {arg!r} in {spec!r}")
        # Each quantile carries mass 1/n; the lowest alpha of the mass, the last one in part.
        mass = jnp.clip(alpha * n - jnp.arange(n), 0.0, 1.0)
        return mass / (alpha * n)
    if kind == "quantile" and arg:
        if not arg.isdigit() or not 1 <= int(arg) <= n:
            raise ValueError(f"quantile index must be an int in 1..{n}, got {arg!r} in {spec!r}")
        return jnp.zeros((n,)).at[int(arg) - 1].set(1.0)
    raise ValueError(f"unknown value {spec!r}; valid values: {', '.join(VALUE_SPECS)}")


def check_settings(value: str, target: str, n_quantiles: int, gamma: float) -> None:
    """Raise ValueError on a bad value spec, target ("pi" or "tau"), quantile count or discount."""
    if n_quantiles <= 0:
        raise ValueError(f"n_quantiles must be > 0, got {n_quantiles}")
    value_weights(value, n_quantiles)
    if target not in ("pi", "tau"):
        raise ValueError(f"unknown target {target!r}; valid targets: pi, tau")
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")


def distribution_value(z, spec: str):
    """The value (...) of quantile vectors z (..., N) under `spec`."""
    return z @ value_weights(spec, z.shape[-1])


def huber(u, kappa):
    """Huber loss of u with threshold kappa > 0: u^2 / 2 inside, kappa (|u| - kappa / 2) outside."""
    a = jnp.abs(u)
    return jnp.where(a <= kappa, 0.5 * u * u, kappa * (a - 0.5 * kappa))


def quantile_huber_loss(pred, target, kappa: float = 1.0):
    """Quantile Huber loss between predicted quantiles pred (N,) and target samples target (M,).

        u_ij = target_j - pred_i,
        rho_i(u) = |tau_i - 1{u < 0}| * L(u),   L = huber(u, kappa) / kappa  (kappa > 0)
                                                L = |u|                      (kappa = 0)
        loss = sum_i mean_j rho_i(u_ij)

    The target is under stop-gradient, and so is the indicator. Returns a scalar.
    """
    if kappa < 0:
        raise ValueError(f"kappa must be >= 0, got {kappa}")
    chex.assert_rank([pred, target], 1)
    tau = quantile_midpoints(pred.shape[-1])
    u = jax.lax.stop_gradient(target)[None, :] - pred[:, None]  # (N, M)
    below = jax.lax.stop_gradient((u < 0.0).astype(pred.dtype))
    base = jnp.abs(u) if kappa == 0 else huber(u, kappa) / kappa
    return jnp.sum(jnp.mean(jnp.abs(tau[:, None] - below) * base, axis=1))


def td_target(reward, discount, terminated, next_value):
    """r + discount * (1 - terminated) * next_value: a terminal step is not bootstrapped, a
    truncated one is. next_value may carry a trailing quantile axis."""
    keep = discount * (1.0 - terminated.astype(jnp.float32))
    if next_value.ndim > reward.ndim:  # a trailing quantile axis
        reward, keep = reward[..., None], keep[..., None]
    return reward + keep * next_value


def dqn_loss(q_taken, target, kappa: float = float("inf")):
    """DQN loss: Huber (kappa) of the TD error, target under stop-gradient, mean over the batch.

    The default kappa = inf is the squared error, whose minimiser is the mean: a Huber loss with a
    small kappa tends to a median-like value when rewards are large (a -20 cliff, a collision).
    """
    chex.assert_equal_shape([q_taken, target])
    u = jax.lax.stop_gradient(target) - q_taken
    return jnp.mean(0.5 * u * u if kappa == float("inf") else huber(u, kappa))


def next_action(next_z, action, spec: str, target: str):
    """The action (batch,) whose distribution at s' bootstraps the target, for a discrete agent.

    next_z (batch, A, N) are the quantiles at s'. target="pi": the greedy action at s' by the value
    `spec` (the agent's policy); target="tau": the same action `action` (trajectory evaluation,
    Z(s, a) = r + gamma Z(s', a)). Actions are chosen by a scalar per action, never per quantile.
    """
    if target == "pi":
        return jnp.argmax(distribution_value(next_z, spec), axis=-1)
    if target == "tau":
        return action
    raise ValueError(f"unknown target {target!r}; valid targets: pi, tau")


def gather_action(z, action):
    """z (batch, A, N) at the given actions (batch,): (batch, N)."""
    chex.assert_rank([z, action], [3, 1])
    return jnp.take_along_axis(z, action[:, None, None], axis=1)[:, 0]


def sac_actor_loss(alpha, log_pi, q):
    """SAC actor loss: mean(alpha * log pi(a|s) - Q(s, a)), a ~ pi (alpha under stop-gradient)."""
    return jnp.mean(jax.lax.stop_gradient(alpha) * log_pi - q)


def sac_temperature_loss(log_alpha, log_pi, target_entropy):
    """Temperature loss: -mean(log_alpha * (log pi + target_entropy)), log pi under stop-gradient.
    With auto-entropy targeting, target_entropy = -|A|."""
    return -jnp.mean(log_alpha * jax.lax.stop_gradient(log_pi + target_entropy))


def soft_next_value(next_z, alpha, next_log_pi):
    """The SAC bootstrap Z(s', a') - alpha log pi(a'|s'), per quantile: (batch, N)."""
    return next_z - (alpha * next_log_pi)[..., None]


def lower_critic(z, spec: str):
    """Of twin critics' quantiles z (2, batch, N), per sample the one with the lower value `spec`
    (the twin-critic minimum of SAC, applied to whole distributions as in QR-SAC): (batch, N)."""
    chex.assert_rank(z, 3)
    chex.assert_axis_dimension(z, 0, 2)
    v = distribution_value(z, spec)  # (2, batch)
    return jnp.where((v[0] <= v[1])[:, None], z[0], z[1])
