"""Networks: an encoder of the observation and heads for the agents (flax.linen).

Quantile heads sort their outputs along the quantile axis, so quantile i is the i-th lowest and
q_1 really is the minimum ("quantile crossing" cannot happen in the output; the gradient flows
through the sort's permutation). A head monotone by construction (q_1 plus cumulative softplus
steps) was tried first and dropped: every quantile then depends on q_1's output, which follows the
bulk of the distribution, and on the cliff walk CQR-DQN's lowest quantile never reached the risk
of a fall (benchmarks.cliffwalk); with sorting each quantile has its own output.

Two computations are written in a form XLA:CPU runs faster than the plain one, with the same
values and gradients (tests/test_update_equivalence.py; docs/speed.md, "The update's cost"):
the sort is by pairwise ranks (`sort_quantiles`), and a strided convolution's patches are cut
from 2 x 2 blocks with a transpose of their own (`patches`).
"""
from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


def sort_quantiles(z):
    """z (..., N) sorted ascending along the last axis: `jnp.sort`'s values and gradient.

    The rank of z_i is the number of z_k before it (lower, or equal at a lower index: ties keep
    their order, as in a stable sort); the sorted vector gathers z by the inverse of the ranks.
    O(N^2) comparisons, but as one vectorised pass: at N = 32 XLA:CPU runs it 4x (forward) to
    5x (forward and gradient) faster than `jnp.sort`, whose comparator is called per comparison
    (measured). For finite z (a NaN has no rank).
    """
    n = z.shape[-1]
    i = jnp.arange(n)
    zi, zk = z[..., :, None], z[..., None, :]
    before = (zk < zi) | ((zk == zi) & (i[None, :] < i[:, None]))  # (..., i, k): z_k before z_i
    rank = jnp.sum(before, axis=-1)  # (..., N)
    order = jnp.sum(jnp.where(rank[..., None, :] == i[:, None], i[None, :], 0), axis=-1)  # rank^-1
    return jnp.take_along_axis(z, jax.lax.stop_gradient(order), axis=-1)


def _blocks_patches(x):
    """The 3 x 3 patches, stride 2, zero padding 1, of x (..., H, W, C), H and W even:
    (..., H/2, W/2, 9C), tap (i, j) of output (p, q) at x[2p + i - 1, 2q + j - 1], order (i, j, C).

    Cut from the 2 x 2 blocks of x: rows 2p and 2p + 1 are block row p, row 2p - 1 is the second
    row of block row p - 1 (zero for p = 0); the same for columns."""
    lead, (h, w, c), nl = x.shape[:-3], x.shape[-3:], x.ndim - 3
    blocks = jnp.moveaxis(x.reshape(lead + (h // 2, 2, w // 2, 2, c)), -4, -3)  # (..., H/2, W/2, 2, 2, C)
    zero = [(0, 0)] * nl
    above = jnp.pad(blocks[..., :-1, :, 1:, :, :], zero + [(1, 0)] + [(0, 0)] * 4)
    rows = jnp.concatenate([above, blocks], axis=-3)  # (..., H/2, W/2, 3, 2, C): taps i = 0, 1, 2
    left = jnp.pad(rows[..., :, :-1, :, 1:, :], zero + [(0, 0), (1, 0)] + [(0, 0)] * 3)
    return jnp.concatenate([left, rows], axis=-2).reshape(lead + (h // 2, w // 2, 9 * c))


def _blocks_patches_transpose(dp, c: int):
    """The transpose of `_blocks_patches`: dp (..., H/2, W/2, 9C) -> (..., H, W, C), each input
    cell the sum of the taps that read it (the taps of row 2p + 1 are i = 2 of block row p and
    i = 0 of block row p + 1; the same for columns)."""
    lead, (h, w), nl = dp.shape[:-3], dp.shape[-3:-1], dp.ndim - 3
    t = dp.reshape(lead + (h, w, 3, 3, c))

    def tap(i, j):
        return t[..., i, j, :]

    def below(v):  # v of block row p + 1, zero past the last
        return jnp.pad(v[..., 1:, :, :], [(0, 0)] * nl + [(0, 1), (0, 0), (0, 0)])

    def right(v):  # v of block column q + 1, zero past the last
        return jnp.pad(v[..., :, 1:, :], [(0, 0)] * nl + [(0, 0), (0, 1), (0, 0)])

    d00 = tap(1, 1)
    d01 = tap(1, 2) + right(tap(1, 0))
    d10 = tap(2, 1) + below(tap(0, 1))
    d11 = tap(2, 2) + right(tap(2, 0)) + below(tap(0, 2)) + below(right(tap(0, 0)))
    d = jnp.stack([jnp.stack([d00, d01], axis=-2), jnp.stack([d10, d11], axis=-2)], axis=-4)  # (..., H/2, 2, W/2, 2, C)
    return d.reshape(lead + (2 * h, 2 * w, c))


@jax.custom_vjp
def _even_patches(x):
    return _blocks_patches(x)


_even_patches.defvjp(lambda x: (_blocks_patches(x), x.shape[-1]),
                     lambda c, dp: (_blocks_patches_transpose(dp, c),))


def patches(x):
    """The 3 x 3 patches, stride 2, zero padding 1, of x (..., H, W, C): (..., ceil(H/2),
    ceil(W/2), 9C), taps in the order (i, j, C), the values of 9 strided slices of the padded x.

    Cut from 2 x 2 blocks (`_blocks_patches`; an odd H or W gets a zero row or column first), with
    a transpose of their own (`_blocks_patches_transpose`): autodiff's transpose of the cut is a
    padded copy of x per tap, summed; this one writes each input cell once. Measured at batch 64:
    the cut 2.3x (32 x 32 x 4) and 1.6x (16 x 16 x 16) faster than the 9 slices."""
    h, w = x.shape[-3], x.shape[-2]
    return _even_patches(jnp.pad(x, [(0, 0)] * (x.ndim - 3) + [(0, h % 2), (0, w % 2), (0, 0)]))


class StridedConv(nn.Module):
    """A 3 x 3 convolution with stride 2 and zero padding 1: (..., H, W, C) -> (..., H/2, W/2, features).

    Written as `patches` and one matmul: XLA:CPU runs the gradient of `lax.conv` about 13x
    slower inside a `lax.scan` (the training loop) than outside it (70 ms against 5.5 ms for this
    encoder's update at batch 64, measured); this form is as fast in both places. The kernel
    (9C, features) is `nn.Dense`'s, rows in the order (i, j, C) of the 3 x 3 taps.
    """

    features: int

    @nn.compact
    def __call__(self, x):
        return nn.Dense(self.features)(patches(x))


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
    """Quantiles (..., n_actions, n_quantiles) of the return of each discrete action, ascending;
    with sort=False unsorted, for a caller that sorts only the actions it uses (`sort_quantiles`)."""

    n_actions: int
    n_quantiles: int
    features: int = 256

    @nn.compact
    def __call__(self, obs, sort: bool = True):
        x = Encoder(self.features)(obs)
        z = nn.Dense(self.n_actions * self.n_quantiles)(x)
        z = z.reshape(z.shape[:-1] + (self.n_actions, self.n_quantiles))
        return sort_quantiles(z) if sort else z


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


class QuantileHead(nn.Module):
    """Quantiles (..., n_quantiles), ascending, of the return of (features, action); action in [-1, 1]^A."""

    n_quantiles: int
    features: int = 256

    @nn.compact
    def __call__(self, x, action):
        x = nn.relu(nn.Dense(self.features)(jnp.concatenate([x, action], axis=-1)))
        return sort_quantiles(nn.Dense(self.n_quantiles)(x))


class QuantileCritic(nn.Module):
    """Quantiles (..., n_quantiles), ascending, of the return of (obs, action); action in [-1, 1]^A."""

    n_quantiles: int
    features: int = 256

    @nn.compact
    def __call__(self, obs, action):
        x = jnp.concatenate([Encoder(self.features)(obs), action], axis=-1)
        x = nn.relu(nn.Dense(self.features)(x))
        return sort_quantiles(nn.Dense(self.n_quantiles)(x))


class TwinQuantileCritic(nn.Module):
    """Two quantile critics: quantiles (2, ..., n_quantiles).

    shared_encoder=False: two independent QuantileCritics (the default). True: one Encoder of the
    observation feeding two independent QuantileHeads (trained by both heads' losses), as image-based
    SAC agents share a critic encoder: the encoder runs once per critic call instead of twice."""

    n_quantiles: int
    features: int = 256
    shared_encoder: bool = False

    @nn.compact
    def __call__(self, obs, action):
        def twins(module):
            return nn.vmap(module, variable_axes={"params": 0}, split_rngs={"params": True},
                           in_axes=None, out_axes=0, axis_size=2)(self.n_quantiles, self.features)
        if self.shared_encoder:
            return twins(QuantileHead)(Encoder(self.features)(obs), action)
        return twins(QuantileCritic)(obs, action)
