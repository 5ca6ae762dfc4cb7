"""The scene rules that make risk real: only a collision is terminal, pedestrians wait for a
vehicle that stands in their way (so stopping is always safe), and the curve's jam clears."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxocc
from jaxocc.sim import actors
from jaxocc.sim.scenes import CURVED_ROAD


def _run(env, params, state, action, steps):
    """(states after each step, infos) of `steps` step_env calls under a fixed action, jitted."""
    def body(s, _):
        _, s, _, _, info = env.step_env(None, s, action, params)
        return s, (s, info)

    return jax.lax.scan(body, state, None, length=steps)[1]


def _standing_at(state, s):
    return state.replace(ego=state.ego.replace(s=jnp.float32(s), l=jnp.float32(0.0), v=jnp.float32(0.0)))


@pytest.fixture(scope="module")
def crossing():
    env = jaxocc.make("pedestrian_crossing")
    return env, env.make_params(difficulty=5, max_steps=40)


def test_an_ego_standing_on_or_before_the_crosswalk_is_never_walked_into(crossing):
    env, params = crossing
    lay = params.layout
    keys = jax.random.split(jax.random.PRNGKey(0), 256)
    stops = jnp.linspace(lay.crosswalk.s - 6.0, lay.crosswalk.s + 2.0, 256)  # nose before, on, past the stripe

    @jax.jit
    def episode(key, s):
        _, state = env.reset(key, params)
        states, info = _run(env, params, _standing_at(state, s), jnp.array([0.0, 0.0]), 40)
        return info["collision"], states.peds.walked[-1]

    collided, walked = jax.vmap(episode)(keys, stops)
    assert not bool(jnp.any(collided))
    # ... and the pedestrians did not vanish: most crossed in front of or behind it, some wait.
    assert float(jnp.mean(walked > 10.0)) > 0.5


def test_an_ego_moving_at_the_speed_limit_is_still_hit_stepping_out_from_behind_the_van(crossing):
    env, params = crossing
    lay = params.layout
    _, state = env.reset(jax.random.PRNGKey(1), params)
    # One pedestrian stepping out of the van's shadow onto the crosswalk as the ego arrives.
    peds = state.peds
    t0 = jnp.array([0.0, 1e3, 1e3, 1e3])
    wp = peds.waypoints.at[0].set(jnp.array([[lay.crosswalk.s, -3.0], [lay.crosswalk.s, -3.0], [lay.crosswalk.s, -3.0],
                                             [lay.crosswalk.s, lay.road.left_edge + 3.0]]))
    state = state.replace(peds=peds.replace(waypoints=wp, t0=t0, speed=jnp.full(4, 1.5), walked=jnp.zeros(4)))
    v = lay.road.speed_limit
    # At t = 1.8 s the pedestrian is at l = -0.3, in the lane; the ego reaches the crosswalk then.
    state = state.replace(ego=state.ego.replace(s=jnp.float32(lay.crosswalk.s - 2.2 - 1.8 * v), v=jnp.float32(v)))
    _, info = _run(env, params, state, jnp.array([v, 0.0]), 4)
    assert bool(jnp.any(info["collision"]))
    assert bool(info["terminated"][jnp.argmax(info["collision"])])


def test_a_held_pedestrian_crosses_once_the_ego_has_gone(crossing):
    env, params = crossing
    lay = params.layout
    _, state = env.reset(jax.random.PRNGKey(2), params)
    wp = state.peds.waypoints.at[0].set(jnp.array([[lay.crosswalk.s, -4.0], [lay.crosswalk.s, -4.0], [lay.crosswalk.s, -4.0],
                                                   [lay.crosswalk.s, lay.road.left_edge + 3.0]]))
    peds = state.peds.replace(waypoints=wp, t0=jnp.array([0.0, 1e3, 1e3, 1e3]), speed=jnp.full(4, 1.5),
                              walked=jnp.zeros(4))
    # The ego stands across the pedestrian's path on the crosswalk.
    state = _standing_at(state.replace(peds=peds), lay.crosswalk.s)
    states, info = _run(env, params, state, jnp.array([0.0, 0.0]), 8)
    held = float(states.peds.walked[-1, 0])
    assert not bool(jnp.any(info["collision"])) and held < 2.5  # it waits at the ego's side
    assert float(states.peds.walked[-1, 0]) == pytest.approx(float(states.peds.walked[-3, 0]))
    # The ego drives off; the pedestrian goes on and reaches the far side.
    states2, info2 = _run(env, params, jax.tree.map(lambda x: x[-1], states), jnp.array([6.0, 0.0]), 10)
    pos, _ = actors.pedestrian_positions(jax.tree.map(lambda x: x[-1], states2.peds), 18.0)
    assert not bool(jnp.any(info2["collision"]))
    assert float(pos[0, 1]) > lay.road.left_edge


def test_the_jam_car_stands_until_its_jam_clears_then_drives_off():
    veh = actors.Vehicle(s0=jnp.float32(60.0), clear_time=jnp.float32(12.0), present=jnp.array(True))
    sv = CURVED_ROAD.stopped_vehicle
    s, v = actors.vehicle_s(veh, jnp.array([0.0, 11.9, 12.0, 13.0, 12.0 + sv.cruise_speed / sv.accel, 30.0]),
                            CURVED_ROAD)
    np.testing.assert_allclose(np.asarray(v), [0, 0, 0, sv.accel, sv.cruise_speed, sv.cruise_speed], atol=1e-5)
    t_acc = sv.cruise_speed / sv.accel
    np.testing.assert_allclose(np.asarray(s), [60, 60, 60, 60 + 0.5 * sv.accel,
                                               60 + 0.5 * sv.accel * t_acc ** 2,
                                               60 + 0.5 * sv.accel * t_acc ** 2 + sv.cruise_speed * (18 - t_acc)],
                               atol=1e-4)
    lo, hi = sv.clear_time_range
    keys = jax.random.split(jax.random.PRNGKey(3), 1000)
    clear = jax.vmap(lambda k: actors.sample_vehicle(k, CURVED_ROAD, 0.1).clear_time)(keys)
    assert lo <= float(clear.min()) and float(clear.max()) <= hi and float(clear.std()) > 0.2 * (hi - lo)
    # on the 0.1 s sub-step grid, where SUMO ends a stop
    np.testing.assert_allclose(np.asarray(clear) * 10, np.round(np.asarray(clear) * 10), atol=1e-3)


def test_an_ego_that_waits_behind_the_jam_drives_on_after_it_clears():
    env = jaxocc.make("curved_road")
    params = env.make_params(difficulty=5, max_steps=60)
    _, state = env.reset(jax.random.PRNGKey(4), params)
    car = actors.Vehicle(s0=jnp.float32(50.0), clear_time=jnp.float32(6.0), present=jnp.array(True))
    state = state.replace(vehicle=car, ego=state.ego.replace(s=jnp.float32(40.0), v=jnp.float32(0.0)))
    states, info = _run(env, params, state, jnp.array([0.0, 0.0]), 6)  # wait 6 s behind it
    assert not bool(jnp.any(info["collision"]))
    states, info = _run(env, params, jax.tree.map(lambda x: x[-1], states), jnp.array([8.0, 0.0]), 8)
    assert not bool(jnp.any(info["collision"])) and float(states.ego.s[-1]) > 80.0
    # The car it follows is a moving obstacle: driving fast into it before it is away collides.
    state = state.replace(ego=state.ego.replace(s=jnp.float32(20.0), v=jnp.float32(15.0)))
    _, info = _run(env, params, state, jnp.array([15.0, 0.0]), 4)
    assert bool(jnp.any(info["collision"]))


def test_only_a_collision_is_terminal(crossing):
    env, params = crossing
    _, state = env.reset(jax.random.PRNGKey(5), params)
    state = state.replace(peds=state.peds.replace(t0=jnp.full(4, 1e3)))  # nobody crosses
    state = state.replace(ego=state.ego.replace(s=jnp.float32(params.layout.road.length - 5.0)))
    _, _, r, terminated, info = env.step_env(None, state, jnp.array([10.0, 0.0]), params)
    assert bool(info["success"]) and bool(info["truncated"]) and not bool(terminated) and float(r) > 0
