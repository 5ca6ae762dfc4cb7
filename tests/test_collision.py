import jax
import jax.numpy as jnp
from conftest import box

from jaxocc.sim import actors, geometry


def _standing_pedestrian(state, x, y):
    """The state with one pedestrian standing at (x, y) from t = 0 and the others far away."""
    n = state.peds.t0.shape[0]
    pts = jnp.tile(jnp.array([[x, y]], jnp.float32), (3, 1))
    far = jnp.full((3, 2), 1e4, jnp.float32)
    waypoints = jnp.stack([pts] + [far] * (n - 1))
    return state.replace(peds=actors.Pedestrians(waypoints=waypoints, t0=jnp.zeros(n), speed=jnp.ones(n),
                                                 walked=jnp.zeros(n)))


def _at(state, s, v):
    return state.replace(ego=state.ego.replace(s=jnp.float32(s), v=jnp.float32(v)))


def test_fast_pass_through_a_pedestrian_inside_one_step_is_caught(crossing):
    params = crossing.make_params(difficulty=1)
    _, state = crossing.reset(jax.random.PRNGKey(0), params)
    state = _standing_pedestrian(_at(state, 20.0, 20.0), 30.0, 0.0)
    # Checked only at the step's ends, the boxes would not touch: start s = 20, end s = 40.
    ped = jnp.array([[30.0, 0.0]])
    for s in (20.0, 40.0):
        ego_box = box(s, 0.0, 0.0, 2.25, 0.9)
        assert not bool(geometry.box_circle_overlap(ego_box, ped, 0.3)[0])
    _, new, r, done, info = crossing.step_env(None, state, jnp.array([20.0, 0.0]), params)
    assert bool(info["collision"]) and bool(done) and bool(info["terminated"])
    assert float(r) == 0.0
    assert not bool(info["success"]) and not bool(info["truncated"])
    # The ego stops at the first sub-step in contact: its front within one sub-step of the pedestrian.
    front = float(new.ego.s) + 2.25
    assert 29.7 <= front <= 29.7 + 2.0 + 1e-3


def test_no_collision_with_a_pedestrian_beside_the_lane(crossing):
    params = crossing.make_params(difficulty=1)
    _, state = crossing.reset(jax.random.PRNGKey(0), params)
    state = _standing_pedestrian(_at(state, 20.0, 20.0), 30.0, -1.5)  # gap 1.5 - 0.9 - 0.3 = 0.3 m
    _, _, r, done, info = crossing.step_env(None, state, jnp.array([20.0, 0.0]), params)
    assert not bool(info["collision"]) and not bool(done)
    assert float(info["progress"]) > 35.0  # it drove past


def test_stopped_vehicle_and_barrier_collisions(curved):
    params = curved.make_params(difficulty=5)
    _, state = curved.reset(jax.random.PRNGKey(0), params)
    s_vehicle = float(state.vehicle.s0)
    state = state.replace(vehicle=state.vehicle.replace(present=jnp.array(True), clear_time=jnp.float32(1e3)))
    state = _at(state, s_vehicle - 12.0, 12.0)
    _, _, _, _, info = curved.step_env(None, state, jnp.array([12.0, 0.0]), params)
    assert bool(info["collision"])
    state = state.replace(vehicle=state.vehicle.replace(present=jnp.array(False)))
    _, _, _, _, info = curved.step_env(None, state, jnp.array([12.0, 0.0]), params)
    assert not bool(info["collision"])
    # At d5 the barrier's rim is at l = 1.75 + 0.5 = 2.25 m: the ego's left side (l + 0.9) touches
    # it from l = 1.35 m on.
    for l, touches in ((1.2, False), (1.5, True)):
        beside = state.replace(ego=state.ego.replace(l=jnp.float32(l)))
        _, _, _, _, info = curved.step_env(None, beside, jnp.array([12.0, l]), params)
        assert bool(info["collision"]) == touches
