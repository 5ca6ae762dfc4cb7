"""Batched rollouts: `jax.vmap` of an env's step inside one `lax.scan`.

    log = rollout(env, params, act, reset_keys, key, steps, record=fields("speed", "collision"))

`len(reset_keys)` envs start from `env.reset(reset_keys[i], params)` and take `steps` vector steps
of act(obs (B, ...), key) -> actions (B, ...); step t's env keys are split from the t-th of
`steps` keys split from `key`. Each env restarts when its episode ends (`env.step`), so env i's
first episode is exactly the episode reset from reset_keys[i]. `record(obs, reward, terminated,
truncated, info)` says what to keep of each step (default: `fields()`); the log is its output
stacked over steps, leading axis `steps`.

    state0, log = episodes(env, params, act, reset_keys, steps, record, step_keys=None)

drives one episode per reset key, without auto-reset (`env.step_env`), for probes and per-episode
statistics: see its doc.

    (obs, state), log = stepwise(env, params, act, reset_keys, key, steps, record)

is rollout's result (the same keys, the same env program), driven from Python one step at a
time: the env's batched reset and step are compiled once per env (`batched`) and shared by every
policy driven through it, and only act is compiled per call. Where many policies are evaluated
on one scene (Table 1, the SUMO replays) this saves one env compilation per policy. The log is
rollout's to the bit for a simple act; a network compiled apart from the env may round its
outputs differently from the same network fused with it, so a greedy choice on a knife edge can
flip (docs/api.md).
"""
from __future__ import annotations

import functools
from typing import Callable

import jax
import jax.numpy as jnp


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


def episodes(env, params, act: Callable, reset_keys, steps: int, record: Callable, step_keys=None):
    """(the states after reset, the log) of one episode per env from env.reset(reset_keys[i]), no
    auto-reset: `steps` steps of act(obs) -> action for ONE observation (vmapped here). Step t of
    env i uses step_keys[t, i] ((steps, B) keys; None: the env's step without a key).
    `record(obs, state, action, alive, info)` sees each step's observation, state and action
    before the step, alive (B,) (its episode had not ended before the step) and the step's info;
    the log is its output stacked over steps. Jit it (or its caller)."""
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(reset_keys, params)
    step = jax.vmap(env.step_env, in_axes=(None if step_keys is None else 0, 0, 0, None))

    def body(carry, k):
        obs, state, alive = carry
        action = jax.vmap(act)(obs)
        next_obs, next_state, _, terminated, info = step(k, state, action, params)
        log = record(obs, state, action, alive, info)
        return (next_obs, next_state, alive & ~(terminated | info["truncated"])), log

    alive = jnp.ones(obs.shape[0], bool)
    return state, jax.lax.scan(body, (obs, state, alive), step_keys, length=steps)[1]


@functools.lru_cache(maxsize=None)
def batched(env, params) -> tuple:
    """(reset, step) of env at params, jitted and batched: reset(keys (B,)) -> (obs, states);
    step(keys (B,), states, actions (B, ...)) -> (obs, states, reward, terminated, truncated,
    info), auto-resetting. Compiled once per (equal) env and params: params are constants of the
    program, as in a jitted rollout, so the env's numbers are rollout's to the last bit (a policy's,
    compiled apart, may not be: see the module doc)."""
    reset = jax.jit(jax.vmap(lambda k: env.reset(k, params)))
    step = jax.jit(jax.vmap(lambda k, s, a: env.step(k, s, a, params)))
    return reset, step


def stepwise(env, params, act: Callable, reset_keys, key, steps: int, record: Callable | None = None):
    """rollout(env, params, act, reset_keys, key, steps, record), step by step from Python with
    the env's shared compiled program (`batched`); the same keys. See the module doc. Do not jit it."""
    record = record or fields()
    reset, step = batched(env, params)
    act = jax.jit(act)
    obs, state = reset(reset_keys)
    n = obs.shape[0]
    log = []
    for k in jax.random.split(key, steps):
        action = act(obs, jax.random.fold_in(k, 1))
        obs, state, reward, terminated, truncated, info = step(jax.random.split(k, n), state, action)
        log.append(record(obs, reward, terminated, truncated, info))
    return (obs, state), jax.tree.map(lambda *x: jnp.stack(x), *log)
