import jax
import jax.numpy as jnp
import numpy as np

from jaxocc.sim import cliffwalk
from jaxocc.sim.cliffwalk import DOWN, RIGHT, UP, CliffParams, CliffState, CliffWalk

ENV = CliffWalk()


def at(row, col):
    return CliffState(row=jnp.int32(row), col=jnp.int32(col), t=jnp.int32(0))


def test_moves_cliff_goal_and_slip():
    p = CliffParams(slip=0.0)
    key = jax.random.PRNGKey(0)
    obs, s, r, done, info = ENV.step_env(key, at(2, 3), RIGHT, p)
    assert (int(s.row), int(s.col), float(r), bool(done)) == (2, 4, -1.0, False)
    assert obs.shape == (32,) and float(obs[2 * 8 + 4]) == 1.0
    _, s, r, done, info = ENV.step_env(key, at(2, 3), DOWN, p)
    assert float(r) == -20.0 and bool(done) and bool(info["collision"]) and bool(info["terminated"])
    _, s, r, done, info = ENV.step_env(key, at(2, 7), DOWN, p)
    assert float(r) == -1.0 and bool(info["success"]) and bool(info["terminated"])
    # With slip 1 every action becomes a move down.
    _, s, r, done, _ = ENV.step_env(key, at(2, 3), UP, p.replace(slip=1.0))
    assert float(r) == -20.0 and bool(done)
    slips = jax.vmap(lambda k: ENV.step_env(k, at(0, 3), UP, p.replace(slip=0.1))[1].row)(jax.random.split(key, 4000))
    assert 0.08 < float(jnp.mean(slips == 1)) < 0.12


def test_time_limit_truncates():
    p = CliffParams(max_steps=3)
    state = at(0, 0)
    for _ in range(3):
        _, state, _, terminated, info = ENV.step_env(jax.random.PRNGKey(0), state, UP, p.replace(slip=0.0))
    assert not bool(terminated) and bool(info["truncated"]) and not bool(info["terminated"])
    assert bool(ENV.is_truncated(state, p))


def test_value_iteration_gives_the_paper_paths():
    for slip, kind in ((0.01, 1), (0.1, 2)):
        params = CliffParams(slip=slip)
        q = cliffwalk.optimal_values(params)
        path = ENV.greedy_path(lambda o: int(np.argmax(q.reshape(-1, 4)[int(np.argmax(o))])), params)
        assert cliffwalk.path_kind(path, params) == kind
    # Deterministic: the shortest path, 9 steps.
    q = cliffwalk.optimal_values(CliffParams(slip=0.0))
    assert q[3, 0].max() == -9.0
