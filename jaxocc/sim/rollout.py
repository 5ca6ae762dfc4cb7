"""One batched rollout: `jax.vmap` of an env's auto-resetting step inside one `lax.scan`.

    log = rollout(env, params, act, reset_keys, key, steps, record=fields("speed", "collision"))

`len(reset_keys)` envs start from `env.reset(reset_keys[i], params)` and take `steps` vector steps
of act(obs (B, ...), key) -> actions (B, ...); step t's env keys are split from the t-th of
`steps` keys split from `key`. Each env restarts when its episode ends (`env.step`), so env i's
first episode is exactly the episode reset from reset_keys[i]. `record(obs, reward, terminated,
truncated, info)` says what to keep of each step (default: `fields()`); the log is its output
stacked over steps, leading axis `steps`.
"""
from __future__ import annotations

from typing import Callable

import jax


def fields(*names: str) -> Callable:
    """A recorder of reward, terminated, truncated, done and the info fields `names` (B,) per step."""

    def record(obs, reward, terminated, truncated, info):
        del obs
        return dict({n: info[n] for n in names}, reward=reward, terminated=terminated,
                    truncated=truncated, done=terminated | truncated)

    return record


def rollout(env, params, act: Callable, reset_keys, key, steps: int, record: Callable | None = None,
            carry=None):
    """((obs, state) after the last step, the log): see the module doc. Jit it (or its caller).

    `carry` (obs, state) continues from an earlier rollout instead of resetting from reset_keys.
    """
    record = record or fields()
    if carry is None:
        carry = jax.vmap(env.reset, in_axes=(0, None))(reset_keys, params)
    n = carry[0].shape[0]
    step = jax.vmap(env.step, in_axes=(0, 0, 0, None))

    def body(carry, k):
        obs, state = carry
        action = act(obs, jax.random.fold_in(k, 1))
        obs, state, reward, terminated, truncated, info = step(jax.random.split(k, n), state, action, params)
        return (obs, state), record(obs, reward, terminated, truncated, info)

    return jax.lax.scan(body, carry, jax.random.split(key, steps))
