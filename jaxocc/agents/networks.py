"""Networks: an encoder of the observation and heads for the agents (flax.linen).

Quantile heads sort their outputs along the quantile axis, so quantile i is the i-th lowest and
q_1 really is the minimum ("quantile crossing" cannot happen in the output; the gradient flows
through the sort's permutation). A head monotone by construction (q_1 plus cumulative softplus
steps) was tried first and dropped: every quantile then depends on q_1's output, which follows the
bulk of the distribution, and on the cliff walk CQR-DQN's lowest quantile never reached the risk
of a fall (benchmarks.cliffwalk); with sorting each quantile has its own output.
"""
from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax.numpy as jnp


class StridedConv(nn.Module):
    """A 3 x 3 convolution with stride 2 and zero padding 1: (..., H, W, C) -> (..., H/2, W/2, features).

    Written as 9 strided slices and one matmul. XLA:CPU runs the gradient of `lax.conv` about 13x
    slower inside a `lax.scan` (the training loop) than outside it (70 ms against 5.5 ms for this
    encoder's update at batch 64, measured); this form is as fast in both places.
    """

    features: int

    @nn.compact
    def __call__(self, x):
        h, w = x.shape[-3], x.shape[-2]
        padded = jnp.pad(x, [(0, 0)] * (x.ndim - 3) + [(1, 1), (1, 1), (0, 0)])
        patches = [padded[..., i:i + h:2, j:j + w:2, :] for i in range(3) for j in range(3)]
        return nn.Dense(self.features)(jnp.concatenate(patches, axis=-1))


class Encoder(nn.Module):
    """A small CNN for image observations (H, W, C), an MLP for vectors; returns features."""

    features: int = 256
    channels: Sequence[int] = (16, 32, 32)

    @nn.compact
    def __call__(self, obs):
        x = obs.astype(jnp.float32)
        if x.ndim >= 3:  # (..., H, W, C)
            for c in self.channels:
                x = nn.relu(StridedConv(c)(x))
            x = x.reshape(x.shape[:-3] + (-1,))
        return nn.relu(nn.Dense(self.features)(x))


class DiscreteQuantileNetwork(nn.Module):
    """Quantiles (..., n_actions, n_quantiles) of the return of each discrete action, ascending."""

    n_actions: int
    n_quantiles: int
    features: int = 256

    @nn.compact
    def __call__(self, obs):
        x = Encoder(self.features)(obs)
        z = nn.Dense(self.n_actions * self.n_quantiles)(x)
        z = z.reshape(z.shape[:-1] + (self.n_actions, self.n_quantiles))
        return jnp.sort(z, axis=-1)


class GaussianActor(nn.Module):
    """The continuous actor: mean and log std (..., action_dim) of a Gaussian over pre-squash
    actions u; the action is tanh(u) in [-1, 1]^A (jaxocc.agents.sac maps it to the env's ranges)."""

    action_dim: int
    features: int = 256
    log_std_range: Sequence[float] = (-5.0, 2.0)

    @nn.compact
    def __call__(self, obs):
        x = Encoder(self.features)(obs)
        mean = nn.Dense(self.action_dim)(x)
        log_std = jnp.clip(nn.Dense(self.action_dim)(x), *self.log_std_range)  # starts near std 1
        return mean, log_std


class QuantileCritic(nn.Module):
    """Quantiles (..., n_quantiles), ascending, of the return of (obs, action); action in [-1, 1]^A."""

    n_quantiles: int
    features: int = 256

    @nn.compact
    def __call__(self, obs, action):
        x = jnp.concatenate([Encoder(self.features)(obs), action], axis=-1)
        x = nn.relu(nn.Dense(self.features)(x))
        return jnp.sort(nn.Dense(self.n_quantiles)(x), axis=-1)


class TwinQuantileCritic(nn.Module):
    """Two independent QuantileCritics: quantiles (2, ..., n_quantiles)."""

    n_quantiles: int
    features: int = 256

    @nn.compact
    def __call__(self, obs, action):
        twins = nn.vmap(QuantileCritic, variable_axes={"params": 0}, split_rngs={"params": True},
                        in_axes=None, out_axes=0, axis_size=2)
        return twins(self.n_quantiles, self.features)(obs, action)
