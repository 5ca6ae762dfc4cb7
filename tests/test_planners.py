"""The rule-based planners on hand-built observations."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxocc
from jaxocc.agents import planners
from jaxocc.sim import ogm


@pytest.fixture(scope="module")
def scene():
    env = jaxocc.make("pedestrian_crossing")
    params = env.make_params(difficulty=1)
    obs, _ = env.reset(jax.random.PRNGKey(0), params)  # at t = 0 no pedestrian is out yet
    return env, params, obs


def with_cell(obs, row, col, value):
    return obs.at[row, col, 0].set(value).at[row, col, 1].set(value)


def test_fixed_drives_at_the_speed_limit(scene):
    env, params, obs = scene
    act = planners.for_env("fixed", env, params)
    np.testing.assert_allclose(np.asarray(act(jnp.stack([obs, obs]))), [[10.0, 0.0]] * 2)


def test_naive_brakes_for_an_object_in_its_lane_and_not_for_one_off_the_road(scene):
    env, params, obs = scene
    act = jax.jit(planners.for_env("naive", env, params))
    v0 = float(obs[0, 0, 3]) * params.speed_scale
    clear = np.asarray(act(obs))
    assert clear[0] > v0  # nothing ahead: towards the limit
    cells = ogm.cell_geometry(params.grid)
    col = int(np.argmin(np.abs(cells.y[0] - 0.0)))  # the ego's own column
    row = int(np.argmin(np.abs(cells.x[:, 0] - 12.0)))  # 12 m ahead
    ahead = np.asarray(act(with_cell(obs, row, col, ogm.OCCUPIED)))
    assert ahead[0] < v0 - 1.0 and ahead[0] < clear[0] - 3.0  # brakes
    off_road = int(np.argmin(np.abs(cells.y[0] - 12.0)))  # 12 m to the left, off the road
    np.testing.assert_allclose(np.asarray(act(with_cell(obs, row, off_road, ogm.OCCUPIED))), clear)


def test_aware_slows_before_an_unknown_cell_beside_its_path_and_shifts_away(scene):
    env, params, obs = scene
    aware = jax.jit(planners.for_env("aware", env, params))
    fixed = planners.for_env("fixed", env, params)
    cells = ogm.cell_geometry(params.grid)
    row = int(np.argmin(np.abs(cells.x[:, 0] - 8.0)))
    right = int(np.argmin(np.abs(cells.y[0] + 3.0)))  # 3 m right of the ego: the sidewalk
    assert float(obs[row, right, 2]) > 0  # a place where road users may be
    hidden = with_cell(obs, row, right, ogm.UNKNOWN)
    a_clear, a_hidden = np.asarray(aware(obs)), np.asarray(aware(hidden))
    assert a_hidden[0] < a_clear[0] - 2.0  # slows for what it cannot see
    assert a_hidden[1] > 0.0  # and moves left, away from it
    assert np.asarray(fixed(hidden))[0] == pytest.approx(10.0)  # fixed does not care


def test_unknown_planner():
    with pytest.raises(ValueError, match="unknown planner 'careful'; valid planners: fixed, naive, aware"):
        planners.make("careful", ogm.GridParams(), planners.PlannerParams(speed_limit=10.0))


def test_stopping_speeds_by_hand():
    # with no step to cover first: v^2 / (2 decel) = distance, 64 / 8 = 8 m
    assert float(planners.next_speed_to_stop(8.0, 0.0, 4.0, 0.0)) == pytest.approx(8.0)
    assert float(planners.next_speed_to_stop(-1.0, 0.0, 4.0, 0.0)) == 0.0
    # from 6 m/s, ending the step at 4 m/s covers (6 + 4) / 2 = 5 m, then 16 / 8 = 2 m to stop
    assert float(planners.next_speed_to_stop(7.0, 6.0, 4.0, 1.0)) == pytest.approx(4.0)
    assert float(planners.next_speed_to_stop(2.0, 6.0, 4.0, 1.0)) == 0.0  # too close: brake


def test_aware_stops_before_a_car_in_its_lane_but_not_for_a_wall_beside_it():
    env = jaxocc.make("curved_road")
    params = env.make_params(difficulty=1)
    obs, _ = env.reset(jax.random.PRNGKey(0), params)
    aware = jax.jit(planners.for_env("aware", env, params))
    cells = ogm.cell_geometry(params.grid)
    row = int(np.argmin(np.abs(cells.x[:, 0] - 6.0)))
    centre = int(np.argmin(np.abs(cells.y[0])))
    assert np.asarray(aware(with_cell(obs, row, centre, ogm.OCCUPIED)))[0] < 0.0  # brakes hard
    wall = obs
    for r in range(32):  # on every row, the off-road cell nearest 2.4 m left of the ego: a wall
        cols = [c for c in range(32) if float(obs[r, c, 2]) < 0.5]
        if cols:
            wall = wall.at[r, min(cols, key=lambda c: abs(float(cells.y[r, c]) - 2.4)), 0].set(ogm.OCCUPIED)
    assert np.asarray(aware(wall))[0] > 5.0  # drives on
