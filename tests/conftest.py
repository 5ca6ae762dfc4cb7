import jax
import jax.numpy as jnp
import pytest

import jaxocc


@pytest.fixture(scope="session")
def crossing():
    return jaxocc.make("pedestrian_crossing")


@pytest.fixture(scope="session")
def curved():
    return jaxocc.make("curved_road")


def box(x, y, yaw, hl, hw):
    """A box array (5,): centre, yaw, half length, half width."""
    return jnp.array([x, y, yaw, hl, hw], jnp.float32)


def rollout(env, params, key, actions):
    """Python loop of a jitted env.step_env from env.reset(key): lists of obs, rewards, dones, infos."""
    step = jax.jit(env.step_env)
    obs, state = env.reset(key, params)
    out = {"obs": [obs], "reward": [], "done": [], "info": [], "state": [state]}
    for a in actions:
        obs, state, r, d, info = step(key, state, a, params)
        out["obs"].append(obs)
        out["reward"].append(r)
        out["done"].append(d)
        out["info"].append(info)
        out["state"].append(state)
    return out
