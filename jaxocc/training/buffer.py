"""A uniform replay buffer that lives inside jit: a ring of fixed-size arrays.

Own implementation rather than flashbax: the agents need only add-a-batch and sample-uniformly,
and a plain pytree of arrays is simple to checkpoint with flax.serialization.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class Buffer:
    """Transitions in a ring: `data` is a pytree of arrays (capacity, ...)."""

    data: dict
    pos: jnp.ndarray  # int32, where the next transition goes
    size: jnp.ndarray  # int32, how many are stored

    @property
    def capacity(self) -> int:
        return jax.tree.leaves(self.data)[0].shape[0]


def init(example: dict, capacity: int) -> Buffer:
    """An empty buffer for transitions shaped like `example` (one transition, no batch axis)."""
    if capacity <= 0:
        raise ValueError(f"buffer capacity must be > 0, got {capacity}")
    data = jax.tree.map(lambda x: jnp.zeros((capacity,) + jnp.shape(x), jnp.asarray(x).dtype), example)
    return Buffer(data=data, pos=jnp.int32(0), size=jnp.int32(0))


def add(buffer: Buffer, batch: dict) -> Buffer:
    """Append a batch of transitions (leading axis n <= capacity), overwriting the oldest."""
    n = jax.tree.leaves(batch)[0].shape[0]
    cap = buffer.capacity
    idx = (buffer.pos + jnp.arange(n)) % cap
    data = jax.tree.map(lambda d, b: d.at[idx].set(b.astype(d.dtype)), buffer.data, batch)
    return Buffer(data=data, pos=(buffer.pos + n) % cap, size=jnp.minimum(buffer.size + n, cap))


def sample(buffer: Buffer, key, batch_size: int) -> dict:
    """batch_size transitions drawn uniformly, with replacement, from those stored."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    return jax.tree.map(lambda d: d[idx], buffer.data)
