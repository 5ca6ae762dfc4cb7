import jax
import jax.numpy as jnp
import numpy as np

from jaxocc.sim import actors, road
from jaxocc.sim.scenes import CURVED_ROAD, PEDESTRIAN_CROSSING


def test_pedestrians_cross_the_road():
    lay = PEDESTRIAN_CROSSING
    peds = jax.vmap(lambda k: actors.sample_pedestrians(k, lay, 5))(jax.random.split(jax.random.PRNGKey(0), 200))
    start, _ = jax.vmap(actors.pedestrian_positions, in_axes=(0, None))(peds, 0.0)
    end, present = jax.vmap(actors.pedestrian_positions, in_axes=(0, None))(peds, 60.0)
    occluder_back = lay.road.right_edge - lay.occluder.gap[4] - lay.occluder.width
    assert (np.asarray(start[..., 1]) < occluder_back).all()  # they appear behind the occluder
    assert np.asarray(present).all()
    far_side = np.asarray(end[..., 1]) > lay.road.left_edge
    assert far_side.mean() == 1.0  # all reach the far sidewalk by t = 60 s
    x = np.asarray(end[..., 0])
    assert (np.abs(x - lay.crosswalk.s) <= 0.5 * lay.crosswalk.width).all()  # on the crosswalk
    mid, _ = jax.vmap(actors.pedestrian_positions, in_axes=(0, None))(peds, 8.0)
    on_road = (np.asarray(mid[..., 1]) > lay.road.right_edge) & (np.asarray(mid[..., 1]) < lay.road.left_edge)
    assert 0.05 < on_road.mean() < 0.95  # some are on the road at t = 8 s, not all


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


def test_stopped_vehicle_in_about_half_of_the_episodes(curved):
    keys = jax.random.split(jax.random.PRNGKey(2), 2000)
    _, states = jax.vmap(curved.reset, in_axes=(0, None))(keys, curved.make_params(difficulty=5))
    boxes, present = states.boxes[:, 0], states.box_on[:, 0]
    frac = float(jnp.mean(present))
    assert 0.45 < frac < 0.55  # binomial sd 0.011
    l = road.lateral_offset(boxes[:, 0], boxes[:, 1], CURVED_ROAD)
    assert np.allclose(np.asarray(l), 0.0, atol=1e-3)  # in the ego lane
