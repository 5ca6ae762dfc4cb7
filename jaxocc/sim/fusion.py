"""Keep XLA from recomputing per-environment constants inside per-cell loops.

The OGM and road raster evaluate, for each of the grid's cells, tests whose coefficients are a
few numbers per environment (an obstacle's corners, the ego's heading). Left alone, XLA:CPU may
fuse the computation of those coefficients, trigonometry included, into the per-cell loop and
redo it for every cell of every environment: measured here, that made a batched auto-reset step
7x slower. `materialise` routes the coefficients through a matrix product with the identity,
which XLA computes once, as its own operation, and cannot fuse into its consumers.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp


def materialise(*arrays):
    """The float/bool arrays unchanged (exactly), each computed once before their consumers."""
    flat = jnp.concatenate([jnp.ravel(a).astype(jnp.float32) for a in arrays])
    if flat.shape[0] == 0:
        return arrays
    flat = jnp.dot(flat, jnp.eye(flat.shape[0], dtype=jnp.float32), precision=jax.lax.Precision.HIGHEST)
    out, start = [], 0
    for a in arrays:
        size = a.size
        out.append(flat[start : start + size].reshape(a.shape).astype(a.dtype))
        start += size
    return tuple(out)
