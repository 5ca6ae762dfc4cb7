import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxocc.training import buffer as replay


def test_ring_buffer_adds_wraps_and_samples_what_it_holds():
    buf = replay.init({"x": jnp.zeros(2), "a": jnp.int32(0)}, capacity=5)
    assert buf.capacity == 5 and int(buf.size) == 0
    add = jax.jit(replay.add)
    buf = add(buf, {"x": jnp.ones((3, 2)), "a": jnp.arange(3)})
    assert int(buf.size) == 3 and int(buf.pos) == 3
    buf = add(buf, {"x": 2 * jnp.ones((4, 2)), "a": jnp.arange(10, 14)})
    # 7 added into 5 slots: the two oldest (a = 0, 1) are overwritten by a = 12, 13.
    assert int(buf.size) == 5 and int(buf.pos) == 2
    assert sorted(np.asarray(buf.data["a"]).tolist()) == [2, 10, 11, 12, 13]
    batch = jax.jit(replay.sample, static_argnums=2)(buf, jax.random.PRNGKey(0), 1000)
    assert set(np.asarray(batch["a"]).tolist()) == {2, 10, 11, 12, 13}  # all slots, uniformly
    counts = np.bincount(np.asarray(batch["a"]) % 10, minlength=4)
    assert counts.min() > 120


def test_sampling_a_partly_filled_buffer_never_returns_empty_slots():
    buf = replay.add(replay.init({"a": jnp.int32(0)}, 100), {"a": jnp.arange(1, 4)})
    batch = replay.sample(buf, jax.random.PRNGKey(1), 500)
    assert set(np.asarray(batch["a"]).tolist()) == {1, 2, 3}


def test_bad_capacity():
    with pytest.raises(ValueError, match="capacity"):
        replay.init({"a": jnp.int32(0)}, 0)
