"""Networks: an encoder of the observation and heads for the agents (flax.linen).

Quantile heads are monotone by construction: the first output is q_1 and each next quantile adds
a softplus step, so q_1 <= q_2 <= ... <= q_N always and q_1 really is the lowest quantile
("quantile crossing" cannot happen). Cheaper than sorting, and the gradient needs no permutation.
"""
from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


class Encoder(nn.Module):
    """A small CNN for image observations (H, W, C), an MLP for vectors; returns features."""

    features: int = 256
    channels: Sequence[int] = (16, 32, 32)

    @nn.compact
    def __call__(self, obs):
        x = obs.astype(jnp.float32)
        if x.ndim >= 3:  # (..., H, W, C)
            for c in self.channels:
                x = nn.relu(nn.Conv(c, (3, 3), strides=(2, 2))(x))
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
        return monotone_quantiles(z)


def monotone_quantiles(raw):
    """Ascending quantiles (..., N) from raw outputs (..., N): q_1 = raw_1, then softplus steps."""
    steps = jax.nn.softplus(raw[..., 1:])
    return jnp.concatenate([raw[..., :1], raw[..., :1] + jnp.cumsum(steps, axis=-1)], axis=-1)
