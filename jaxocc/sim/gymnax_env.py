"""Any gymnax environment as a jaxocc `Environment`, so the training loop runs on standard tasks.

    env, params = gymnax_env.make("gymnax:CartPole-v1")     # or "CartPole-v1"

The wrapped env gives the loop what the driving scenes give it: `check_params`, an auto-resetting
`step` with terminated and truncated apart (truncated: the episode reached the env's
`max_steps_in_episode`; a learner bootstraps there) and info["final_observation"], and
info["collision"] (always False: these tasks have none). A Box action space with scalar bounds
(gymnax's Pendulum) is given vector bounds of its shape, as the SAC family expects. Observations
are float32 as the env makes them (train with the loop's obs_quantum 0, its default).
"""
from __future__ import annotations

import jax.numpy as jnp
from flax import struct

from jaxocc.sim.gymnax_base import spaces  # first: it puts gymnax's lazy stand-ins in place
from jaxocc.sim.environment import Environment

import gymnax  # noqa: E402  (the stand-in: its environments load at the first gymnax.make)

PREFIX = "gymnax:"


@struct.dataclass
class WrappedState:
    """The gymnax env's state and its last observation."""

    inner: object
    obs: jnp.ndarray


class GymnaxEnv(Environment):
    """A gymnax env (`inner`, with params of type `params_type`) in jaxocc's Environment form."""

    def __init__(self, env_id: str):
        self.env_id = env_id
        self.inner, self._default = gymnax.make(env_id)

    @property
    def name(self) -> str:
        return PREFIX + self.env_id

    @property
    def default_params(self):
        return self._default

    def check_params(self, params):
        if not isinstance(params, type(self._default)):
            raise TypeError(f"params of {self.name} must be its {type(self._default).__module__}."
                            f"{type(self._default).__name__}, got {type(params).__name__}")
        return params

    def initial_state(self, key, params):
        obs, inner = self.inner.reset_env(key, params)
        return WrappedState(inner=inner, obs=obs)

    def transition(self, key, state, action, params):
        obs, inner, reward, done, _ = self.inner.step_env(key, state.inner, action, params)
        truncated = inner.time >= params.max_steps_in_episode
        info = {"truncated": truncated, "collision": jnp.bool_(False)}
        return WrappedState(inner=inner, obs=obs), jnp.asarray(reward, jnp.float32), done & ~truncated, info

    def observe(self, state, params, first=False):
        return state.obs.astype(jnp.float32), state

    def observation_space(self, params):
        return self.inner.observation_space(params)

    def action_space(self, params):
        space = self.inner.action_space(params)
        if isinstance(space, spaces.Box):
            shape = space.shape or (1,)
            return spaces.Box(jnp.broadcast_to(jnp.asarray(space.low, jnp.float32), shape),
                              jnp.broadcast_to(jnp.asarray(space.high, jnp.float32), shape), shape, jnp.float32)
        return space

    def __hash__(self):
        return hash(self.name)

    def __eq__(self, other):
        return isinstance(other, GymnaxEnv) and other.env_id == self.env_id


def is_gymnax(name: str) -> bool:
    return name.startswith(PREFIX)


def make(name: str):
    """(GymnaxEnv, its default params) for "gymnax:ENV-ID" or "ENV-ID"; ValueError naming the
    valid ids for an unknown one."""
    env_id = name[len(PREFIX):] if is_gymnax(name) else name
    if env_id not in gymnax.registered_envs:
        raise ValueError(f"unknown gymnax env {env_id!r}; valid ids: {', '.join(gymnax.registered_envs)}")
    env = GymnaxEnv(env_id)
    return env, env.default_params
