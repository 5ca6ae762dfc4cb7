"""Auto-reset for batched training: wrap an Env, then `jax.vmap` its reset and step.

On the step that ends an episode, `step` returns the observation of the new episode and puts the
finished episode's last observation in info["final_obs"]; info["terminated"] and
info["truncated"] stay apart, so a learner bootstraps from final_obs on truncation only.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxocc.env import Env, EnvParams, EnvState


class AutoReset:
    """An Env whose step starts a new episode (from `key`) whenever the current one ends."""

    def __init__(self, env: Env):
        self.env = env

    def reset(self, key, params: EnvParams):
        return self.env.reset(key, params)

    def step(self, key, state: EnvState, action, params: EnvParams):
        obs, state, reward, done, info = self.env.step(key, state, action, params)
        obs_reset, state_reset = self.env.reset(key, params)
        state = jax.tree.map(lambda a, b: jnp.where(done, a, b), state_reset, state)
        info = dict(info, final_obs=obs)
        obs = jnp.where(done, obs_reset, obs)
        return obs, state, reward, done, info
