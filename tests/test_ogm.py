import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import box

import jaxocc
from jaxocc.sim import actors, geometry, observation, ogm
from jaxocc.sim.ogm import FREE, OCCUPIED, UNKNOWN, GridParams
from jaxocc.sim.scenes import CURVED_ROAD, SCENES

GRID = GridParams()  # 32 x 32 cells of 1.5 m, 6 m behind: row i centre x = (31.5 - i) * 1.5 - 6


def scene(boxes=(), peds=(), ped_radius=0.3):
    boxes = jnp.asarray(boxes, jnp.float32).reshape(-1, 5)
    peds = jnp.asarray(peds, jnp.float32).reshape(-1, 2)
    return ogm.Obstacles(
        ped_centres=peds,
        ped_radius=jnp.asarray(ped_radius, jnp.float32),
        ped_on=jnp.ones(peds.shape[:1], bool),
        boxes=boxes,
        box_on=jnp.ones(boxes.shape[:1], bool),
        barrier_centres=jnp.zeros((0, 2)),
        barrier_radii=jnp.zeros((0,)),
    )


def test_cell_geometry_by_hand():
    cells = ogm.cell_geometry(GRID)
    assert cells.x[0, 0] == pytest.approx(41.25) and cells.x[31, 0] == pytest.approx(-5.25)
    assert cells.y[0, 0] == pytest.approx(23.25) and cells.y[0, 31] == pytest.approx(-23.25)
    assert GRID.ahead == pytest.approx(42.0)


def test_box_ahead_free_in_front_unknown_behind_occupied_face():
    # Box x in [19, 21], y in [-2, 2]. Its front face x = 19 lies in row 15 (x in [18, 19.5]);
    # columns 14..17 cover y in [-3, 3].
    grid = np.asarray(ogm.occupancy_grid(scene(boxes=[box(20, 0, 0, 1, 2)]), GRID))
    assert (grid[15, 14:18] == OCCUPIED).all()
    assert (grid[16:27, 14:18] == FREE).all()  # between the ego and the box
    assert (grid[14, 15:17] == UNKNOWN).all()  # the box's inside, behind its face
    assert (grid[0:14, 15:17] == UNKNOWN).all()  # its shadow
    assert (grid[0:14, 0:8] == FREE).all()  # far to the left, in plain view
    assert set(np.unique(grid)) <= {FREE, UNKNOWN, OCCUPIED}


def test_cells_beyond_range_are_unknown():
    grid_params = GridParams(max_range=20.0)
    grid = np.asarray(ogm.occupancy_grid(scene(), grid_params))
    r = ogm.cell_geometry(grid_params).r_centre
    assert (grid[r > 20.0] == UNKNOWN).all()
    assert (grid[r <= 20.0] == FREE).all()


def test_a_pedestrian_smaller_than_a_cell_is_occupied_off_centre():
    # Pedestrian near the corner of cell (19, 15): x in [12, 13.5], y in [0, 1.5].
    grid = np.asarray(ogm.occupancy_grid(scene(peds=[[12.2, 1.3]]), GRID))
    assert grid[19, 15] == OCCUPIED
    assert (grid == OCCUPIED).sum() <= 4


def test_a_hidden_pedestrian_is_not_seen():
    # Pedestrian straight behind the box: its cells are unknown, not occupied.
    grid = np.asarray(ogm.occupancy_grid(scene(boxes=[box(20, 0, 0, 1, 2)], peds=[[30.0, 0.2]]), GRID))
    assert (grid[:14] != OCCUPIED).all()


def test_grazing_wall_cells_are_occupied():
    # A long thin wall along x at y = 3: seen at a grazing angle, every cell it crosses up to
    # the range is occupied (column 13 covers y in [3, 4.5]; the wall's face is y = 3).
    # 128 samples along its 77 m perimeter are 0.6 m apart, under half a cell.
    grid_params = GridParams(box_samples=128)
    grid = np.asarray(ogm.occupancy_grid(scene(boxes=[box(20, 3.3, 0, 19, 0.3)]), grid_params))
    rows = [i for i in range(32) if 2.0 <= (31.5 - i) * 1.5 - 6 <= 38.0]
    assert all(grid[i, 13] == OCCUPIED or grid[i, 14] == OCCUPIED for i in rows)


def test_scan_hits_land_in_occupied_cells(crossing):
    params = crossing.make_params(difficulty=5)
    obs, state = crossing.reset(jax.random.PRNGKey(3), params)
    for _ in range(5):
        obs, state, *_ = crossing.step_env(None, state, jnp.array([8.0, 0.0]), params)
    grid = np.asarray(observation.perceive(state, params))
    dist = np.asarray(observation.scan(state, params))
    dirs = ogm.beam_directions(params.grid.n_beams)
    hit = np.isfinite(dist)
    pts = dirs[hit] * dist[hit, None]
    rows = np.floor((GRID.ahead - pts[:, 0]) / 1.5).astype(int)
    cols = np.floor((24.0 - pts[:, 1]) / 1.5).astype(int)
    inside = (rows >= 0) & (rows < 32) & (cols >= 0) & (cols < 32)
    assert inside.sum() > 10
    assert (grid[rows[inside], cols[inside]] == OCCUPIED).mean() >= 0.95


def test_default_surface_sampling_is_finer_than_half_a_cell():
    boxes = [part for lay in SCENES.values() for part in (lay.occluder, lay.stopped_vehicle) if part is not None]
    assert len(boxes) == 2
    for part in boxes:
        assert 2 * (part.length + part.width) / GRID.box_samples <= GRID.resolution / 2
    # The barrier's visible arc, seen from the farthest lateral offset, at every difficulty.

    for d in range(1, 6):
        centre, radius = actors.barrier_circle(CURVED_ROAD, d)
        from_ego = centre - jnp.array([0.0, -1.5])  # ego at l = -1.5 m, s = 0
        arc = np.asarray(geometry.facing_arc(from_ego, radius, GRID.barrier_samples, GRID.max_range))
        assert np.linalg.norm(np.diff(arc, axis=0), axis=1).max() <= GRID.resolution / 2


def test_default_grid_sees_past_the_stopping_distance():
    for lay in SCENES.values():
        stopping = lay.road.speed_limit**2 / (2 * 4.0)  # from the speed limit at 4 m/s^2
        assert GRID.ahead > stopping + lay.ego.length / 2
        assert GRID.max_range >= float(np.hypot(GRID.ahead, GRID.size * GRID.resolution / 2))


def test_bad_grid_values_are_refused():
    with pytest.raises(ValueError, match="grid.size"):
        GridParams(size=0).validate()
    with pytest.raises(ValueError, match="resolution"):
        GridParams(resolution=0.0).validate()
    with pytest.raises(ValueError, match="resolution"):
        GridParams(resolution=-1.5).validate()
    with pytest.raises(ValueError, match="max_range"):
        GridParams(max_range=0.0).validate()
    with pytest.raises(ValueError, match="grid.size"):
        jaxocc.make("curved_road").make_params(grid=GridParams(size=-4))
