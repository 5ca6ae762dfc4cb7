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
        return jnp.sort(z, axis=-1)
