"""The base of jaxocc's JAX envs: gymnax's `Environment`, with the pieces our loops compose.

An env subclasses this and provides four pure pieces:

    check_params(params) -> params                  validated (a clear error otherwise)
    initial_state(key, params) -> state             a new episode, before it is observed
    transition(key, state, action, params) -> (state, reward, terminated, info)
                                                    info holds "truncated" (the time limit)
    observe(state, params, first) -> (obs, state)

From them it has gymnax's API: `reset(key, params)`, the raw `step_env(key, state, action, params)
-> (obs, state, reward, terminated, info)`, and the auto-resetting `step(key, state, action, params)
-> (obs, state, reward, terminated, truncated, info)`, where an episode that ends is restarted and
info["final_observation"] is its last observation (a learner bootstraps from it on truncation).
gymnax's wrappers and gymnax-style trainers run on it unchanged; batch with `jax.vmap`.

`step` is gymnax's contract with a cheaper body: a fresh episode's state is sampled every step and
kept where the episode ended, and the observation is computed once, from the chosen state
(final_observation is a second observation, which XLA drops when it is unused). Selecting between
two finished observations, as gymnax's own `step` does, was measured 3x slower on CPU.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxocc.sim.gymnax_base import environment as gymnax_environment


class Environment(gymnax_environment.Environment):
    """A gymnax environment built from check_params, initial_state, transition and observe."""

    def check_params(self, params):
        raise NotImplementedError

    def initial_state(self, key, params):
        raise NotImplementedError

    def transition(self, key, state, action, params):
        raise NotImplementedError

    def observe(self, state, params, first=False):
        raise NotImplementedError

    def _params(self, params):
        return self.check_params(self.default_params if params is None else params)

    def reset_env(self, key, params):
        return self.observe(self.initial_state(key, params), params, first=True)

    def reset(self, key, params=None):
        """A new episode: (obs, state)."""
        return self.reset_env(key, self._params(params))

    def step_env(self, key, state, action, params):
        """One step without reset: (obs, state, reward, terminated, info)."""
        params = self._params(params)
        state, reward, terminated, info = self.transition(key, state, action, params)
        obs, state = self.observe(state, params)
        return obs, state, reward, terminated, info

    def step(self, key, state, action, params=None):
        """One step, restarting the episode (from `key`) when it ends:
        (obs, state, reward, terminated, truncated, info) with info["final_observation"]."""
        params = self._params(params)
        moved, reward, terminated, info = self.transition(key, state, action, params)
        truncated = info["truncated"]
        done = terminated | truncated
        final_obs, _ = self.observe(moved, params)
        fresh = self.initial_state(jax.random.fold_in(key, 1), params)
        state = jax.tree.map(lambda new, old: jnp.where(done, new, old), fresh, moved)
        obs, state = self.observe(state, params, first=done)
        return obs, state, reward, terminated, truncated, dict(info, final_observation=final_obs)

    def is_truncated(self, state, params):
        return state.t >= params.max_steps
