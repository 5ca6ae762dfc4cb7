import atexit
import functools
import os
import shutil
import tempfile

import pytest

# One XLA compilation cache for the whole test session, its subprocesses included (they inherit the
# variable): the tests compile the same programs again and again (a run, then the same run killed
# and resumed; each CLI in its own process). tests/test_train.py with the slow tests took 305 s
# with it against 410 s without. A fresh folder per session, so no test sees another's; set
# JAX_COMPILATION_CACHE_DIR yourself to keep one.
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="jaxocc-tests-xla-")
    atexit.register(shutil.rmtree, os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)

import jax  # noqa: E402  (after the cache is set)
import jax.numpy as jnp  # noqa: E402

import jaxocc  # noqa: E402

jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])  # if jax came in first


def refused(main, argv, capsys):
    """Run a CLI's main(argv) in-process, check that it exits with code 2, and return its stderr."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2, err
    return err


@pytest.fixture(scope="session")
def crossing():
    return jaxocc.make("pedestrian_crossing")


@pytest.fixture(scope="session")
def curved():
    return jaxocc.make("curved_road")


def box(x, y, yaw, hl, hw):
    """A box array (5,): centre, yaw, half length, half width."""
    return jnp.array([x, y, yaw, hl, hw], jnp.float32)


@functools.lru_cache(maxsize=None)
def jitted_step_env(env):
    """env.step_env jitted once per env (envs are equal, and hash, by layout)."""
    return jax.jit(env.step_env)


def rollout(env, params, key, actions):
    """Python loop of a jitted env.step_env from env.reset(key): lists of obs, rewards, dones, infos."""
    step = jitted_step_env(env)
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
