import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxocc.sim import actors, road
from jaxocc.sim.scenes import CURVED_ROAD, PEDESTRIAN_CROSSING


FAR = jnp.array([-500.0, 0.0, 0.0, 2.25, 0.9])  # a vehicle box far from every path


def _walked(peds, t, lay=PEDESTRIAN_CROSSING, h=0.1):
    """The pedestrians after walking from 0 to t s in sub-steps of h, no vehicle near."""
    def body(p, k):
        return actors.walk(p, k * h, (k + 1) * h, FAR, lay), None

    return jax.lax.scan(body, peds, jnp.arange(round(t / h)))[0]


def test_pedestrians_cross_the_road():
    lay = PEDESTRIAN_CROSSING
    peds = jax.vmap(lambda k: actors.sample_pedestrians(k, lay, 5))(jax.random.split(jax.random.PRNGKey(0), 200))
    start, _ = jax.vmap(actors.pedestrian_positions, in_axes=(0, None))(peds, 0.0)
    end, present = jax.vmap(actors.pedestrian_positions, in_axes=(0, None))(jax.vmap(_walked, in_axes=(0, None))(peds, 60.0), 60.0)
    occluder_back = lay.road.right_edge - lay.occluder.gap[4] - lay.occluder.width
    assert (np.asarray(start[..., 1]) < occluder_back).all()  # they appear behind the occluder
    assert np.asarray(present).all()
    far_side = np.asarray(end[..., 1]) > lay.road.left_edge
    assert far_side.mean() == 1.0  # all reach the far sidewalk by t = 60 s
    x = np.asarray(end[..., 0])
    assert (np.abs(x - lay.crosswalk.s) <= 0.5 * lay.crosswalk.width).all()  # on the crosswalk
    mid, _ = jax.vmap(actors.pedestrian_positions, in_axes=(0, None))(jax.vmap(_walked, in_axes=(0, None))(peds, 8.0), 8.0)
    on_road = (np.asarray(mid[..., 1]) > lay.road.right_edge) & (np.asarray(mid[..., 1]) < lay.road.left_edge)
    assert 0.05 < on_road.mean() < 0.95  # some are on the road at t = 8 s, not all
    # Walking in sub-steps is the closed form speed * (t - t0 - the time held up on the footway)
    # along the path when no vehicle is in the way.
    hold_start, hold = (np.asarray(x) for x in jax.vmap(actors.footway_holdups)(peds))
    t0 = np.asarray(peds.t0)
    held = np.clip(np.minimum(8.0, hold_start + hold) - np.maximum(t0, hold_start), 0.0, None)
    assert 0 < (held > 0).sum() < held.size  # some are held up by 8 s, not all
    u = np.asarray(peds.speed) * (np.clip(8.0 - t0, 0.0, None) - held)
    closed = jax.vmap(actors.position_along)(peds, jnp.asarray(u, jnp.float32))
    np.testing.assert_allclose(np.asarray(mid), np.asarray(closed), atol=1e-3)


def test_pedestrians_appear_at_their_spawn_time():
    peds = actors.sample_pedestrians(jax.random.PRNGKey(1), PEDESTRIAN_CROSSING, 3)
    t0 = np.asarray(peds.t0)
    _, present = actors.pedestrian_positions(peds, float(t0.min()) - 1e-3)
    assert not np.asarray(present).any()
    _, present = actors.pedestrian_positions(peds, float(t0.max()))
    assert np.asarray(present).all()


def test_difficulty_moves_the_occluder_and_barrier_closer():
    lay = PEDESTRIAN_CROSSING
    near_edge = lambda d: float(actors.occluder_box(lay, d)[1] + actors.occluder_box(lay, d)[4])  # noqa: E731
    gaps = [lay.road.right_edge - near_edge(d) for d in range(1, 6)]
    assert np.allclose(gaps, lay.occluder.gap, atol=1e-5)
    assert gaps[4] < gaps[0] and np.all(np.diff(gaps) < 0)
    radius = [float(actors.barrier_circle(CURVED_ROAD, d)[1]) for d in range(1, 6)]
    rim_gap = [CURVED_ROAD.road.curve_radius - CURVED_ROAD.road.left_edge - r for r in radius]
    assert np.allclose(rim_gap, CURVED_ROAD.barrier.gap, atol=1e-4)
    assert np.all(np.diff(rim_gap) < 0)


@pytest.mark.slow
def test_stopped_vehicle_in_about_half_of_the_episodes(curved):
    keys = jax.random.split(jax.random.PRNGKey(2), 2000)
    _, states = jax.vmap(curved.reset, in_axes=(0, None))(keys, curved.make_params(difficulty=5))
    present = states.vehicle.present
    frac = float(jnp.mean(present))
    assert 0.45 < frac < 0.55  # binomial sd 0.011
    boxes = jax.vmap(lambda v: actors.vehicle_box(v, 0.0, CURVED_ROAD))(states.vehicle)
    l = road.lateral_offset(boxes[:, 0], boxes[:, 1], CURVED_ROAD)
    assert np.allclose(np.asarray(l), 0.0, atol=1e-3)  # in the ego lane
    lo, hi = CURVED_ROAD.stopped_vehicle.s_range
    assert lo <= float(states.vehicle.s0.min()) and float(states.vehicle.s0.max()) <= hi


def test_pedestrians_wait_for_a_vehicle_in_their_way_and_go_on_once_it_has_gone():
    lay = PEDESTRIAN_CROSSING
    # One pedestrian walking +y along x = 50 from y = -4; a vehicle box whose near side is at y = -3.
    wp = jnp.array([[[50.0, -4.0], [50.0, -4.0], [50.0, -4.0], [50.0, 8.0]]])
    peds = actors.Pedestrians(waypoints=wp, t0=jnp.zeros(1), speed=jnp.full(1, 1.5), walked=jnp.full(1, 0.25))
    box = jnp.array([50.0, -3.0 + 0.9, 0.0, 2.25, 0.9])  # its gap to the pedestrian: 0.45 m < wait_margin
    held = actors.walk(peds, 0.0, 0.1, box, lay)
    assert float(held.walked[0]) == 0.25  # it does not walk into the vehicle, standing or moving
    # A vehicle beside its path but not in its way (its step does not close the gap): it walks on.
    beside = actors.walk(peds, 0.0, 0.1, box.at[0].add(3.0), lay)
    assert float(beside.walked[0]) > 0.25
    # Once the vehicle has moved on, it goes on.
    gone = actors.walk(held, 0.1, 0.2, box.at[0].add(10.0), lay)
    assert float(gone.walked[0]) == pytest.approx(0.25 + 0.15)


def test_the_path_is_the_footway_the_corner_and_one_stripe_across():
    lay = PEDESTRIAN_CROSSING
    peds = jax.vmap(lambda k: actors.sample_pedestrians(k, lay, 5))(jax.random.split(jax.random.PRNGKey(4), 100))
    wp = np.asarray(peds.waypoints)  # (100, n, 4, 2)
    footway = float(actors.footway_centre(lay, 5)) + actors.FOOTWAY_STRIPE
    np.testing.assert_allclose(wp[..., :2, 1], footway, atol=1e-5)  # along the footway behind the van
    np.testing.assert_allclose(wp[..., 1, 0], lay.crosswalk.s - actors.FOOTWAY_CORNER, atol=1e-4)
    np.testing.assert_allclose(wp[..., 2:, 0], lay.crosswalk.s + actors.CROSSING_STRIPE, atol=1e-4)
    np.testing.assert_allclose(wp[..., 2, 1], lay.road.right_edge, atol=1e-5)  # entering at the road's edge
    assert (wp[..., 0, 0] <= wp[..., 1, 0] + 1e-4).all()  # they start before the corner
