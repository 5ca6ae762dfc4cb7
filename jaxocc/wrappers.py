"""Auto-reset for batched training: wrap an Env, then `jax.vmap` its reset and step.

When an episode ends, `step` starts a new one (from `key`) and returns the new episode's first
observation; the finished episode's last observation is in info["final_obs"], and
info["terminated"] / info["truncated"] stay apart, so a learner bootstraps from final_obs on
truncation only.

Every step also builds a fresh episode and its observation, and keeps it only where the episode
ended. Gathering just the finished envs into a smaller block was measured slower on CPU (the
gather and scatter of observations cost more than the ray casts they save): see the README.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxocc.env import Env, EnvParams, EnvState


class AutoReset:
    """An Env whose step restarts the episode when it ends. Batch it with jax.vmap."""

    def __init__(self, env: Env):
        self.env = env

    def reset(self, key, params: EnvParams):
        return self.env.reset(key, params)

    def step(self, key, state: EnvState, action, params: EnvParams):
        """(obs, state, reward, done, info) with info["final_obs"]; restarts from `key` on done."""
        obs, state, reward, done, info = self.env.step(key, state, action, params)
        obs_new, state_new = self.env.reset(jax.random.fold_in(key, 1), params)
        info = dict(info, final_obs=obs)
        state = jax.tree.map(lambda new, old: jnp.where(done, new, old), state_new, state)
        return jnp.where(done, obs_new, obs), state, reward, done, info
