"""Auto-reset for batched training: wrap an Env, then `jax.vmap` its reset and step.

When an episode ends, `step` starts a new one (from `key`) and returns the new episode's first
observation; the finished episode's last observation is in info["final_obs"], and
info["terminated"] / info["truncated"] stay apart, so a learner bootstraps from final_obs on
truncation only.

A fresh episode's state is sampled every step (cheap) and kept where the episode ended; the
observation is then computed once, from the chosen state. final_obs is a second observation,
computed only if it is used (XLA drops it otherwise). Selecting between two finished observations
instead was measured 3x slower on CPU, as XLA fuses both ray casts into the select.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxocc.env import Env, EnvParams, EnvState


class AutoReset:
    """An env whose step restarts the episode when it ends. Batch it with jax.vmap.

    The env provides check_params, initial_state, transition and observe (as `jaxocc.Env` and
    `jaxocc.cliffwalk.CliffWalk` do).
    """

    def __init__(self, env: Env):
        self.env = env

    def reset(self, key, params: EnvParams):
        return self.env.reset(key, params)

    def step(self, key, state: EnvState, action, params: EnvParams):
        """(obs, state, reward, done, info) with info["final_obs"]; restarts from `key` on done."""
        env = self.env
        params = env.check_params(params)
        moved, reward, done, info = env.transition(key, state, action, params)
        final_obs, _ = env.observe(moved, params)
        fresh = env.initial_state(jax.random.fold_in(key, 1), params)
        state = jax.tree.map(lambda new, old: jnp.where(done, new, old), fresh, moved)
        obs, state = env.observe(state, params, first=done)
        return obs, state, reward, done, dict(info, final_obs=final_obs)
