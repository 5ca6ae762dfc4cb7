import math

import jax.numpy as jnp
import numpy as np
import pytest
from conftest import box

from jaxocc.sim import geometry as g


def test_box_corners_by_hand():
    corners = np.asarray(g.box_corners(box(1.0, 2.0, math.pi / 2, 2.0, 1.0)))
    # Local front-left (2, 1) rotated by 90 degrees is (-1, 2); plus the centre.
    np.testing.assert_allclose(corners[0], [0.0, 4.0], atol=1e-5)
    np.testing.assert_allclose(corners[2], [2.0, 0.0], atol=1e-5)


def test_boxes_overlap_and_apart():
    a = box(0, 0, 0, 2, 1)
    assert bool(g.box_box_overlap(a, box(3.5, 0, 0, 2, 1)))  # 3.5 < 2 + 2
    assert not bool(g.box_box_overlap(a, box(4.5, 0, 0, 2, 1)))
    assert not bool(g.box_box_overlap(a, box(0, 2.5, 0, 2, 1)))  # 2.5 > 1 + 1


def test_rotated_boxes_separated_only_by_a_diagonal_axis():
    # Their axis-aligned bounding boxes overlap, but the diagonal axis separates them:
    # the rotated box starts 2.546 - 1 = 1.546 m along the diagonal, the square ends at 1.414 m.
    a = box(0, 0, 0, 1, 1)
    b = box(1.8, 1.8, math.pi / 4, 1.0, 0.2)
    assert not bool(g.box_box_overlap(a, b))
    assert bool(g.box_box_overlap(a, box(1.6, 1.6, math.pi / 4, 1.0, 0.2)))


def test_box_circle_overlap_by_hand():
    b = box(0, 0, 0, 2, 1)
    centres = jnp.array([[2.2, 0.0], [2.4, 0.0], [2.2, 1.2], [2.25, 1.25]])
    hits = np.asarray(g.box_circle_overlap(b, centres, 0.3))
    # Gaps to the box: 0.2, 0.4, hypot(0.2, 0.2) = 0.283, hypot(0.25, 0.25) = 0.354.
    assert hits.tolist() == [True, False, True, False]


def test_ray_box_distance_by_hand():
    dirs = jnp.array([[1.0, 0.0], [0.0, 1.0], [math.sqrt(0.5), math.sqrt(0.5)]])
    d = np.asarray(g.ray_box_distance(dirs, box(10, 0, 0, 1, 1)))
    assert d[0] == pytest.approx(9.0)
    assert np.isinf(d[1]) and np.isinf(d[2])
    d_rot = np.asarray(g.ray_box_distance(dirs[:1], box(10, 0, math.pi / 4, 1, 1)))
    assert d_rot[0] == pytest.approx(10 - math.sqrt(2), abs=1e-4)  # the corner points at the ray


def test_ray_circle_distance_by_hand():
    dirs = jnp.array([[1.0, 0.0], [0.6, 0.8]])
    d = np.asarray(g.ray_circle_distance(dirs, jnp.array([10.0, 0.0]), 1.0))
    assert d[0] == pytest.approx(9.0)
    assert np.isinf(d[1])
    inside = np.asarray(g.ray_circle_distance(dirs, jnp.array([0.5, 0.0]), 1.0))
    assert inside.tolist() == [0.0, 0.0]


def _ray_blocked(points, dist_fn):
    """Brute force: cast a ray to each point and compare the hit distance with its range."""
    r = np.linalg.norm(points, axis=1)
    dirs = jnp.asarray(points / r[:, None])
    return np.asarray(dist_fn(dirs)) < r


@pytest.mark.parametrize("seed", range(5))
def test_shadows_equal_brute_force_ray_casting(seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-30, 30, size=(4000, 2)).astype(np.float32)
    b = box(*rng.uniform(-15, 15, 2), rng.uniform(-3, 3), *rng.uniform(0.5, 4, 2))
    if bool(g.box_circle_overlap(b, jnp.zeros(2), 0.5)):
        b = b.at[0].add(20.0)
    want = _ray_blocked(pts, lambda d: g.ray_box_distance(d, b))
    got = np.asarray(g.box_shadow(pts[:, 0], pts[:, 1], g.box_shadow_coefficients(b)))
    assert want.sum() > 20
    assert (want != got).sum() <= 2  # points on the boundary may round either way

    c = jnp.asarray(rng.uniform(-15, 15, 2), jnp.float32)
    radius = float(rng.uniform(0.3, 5.0))
    if float(jnp.linalg.norm(c)) < radius + 0.5:
        c = c + 20.0
    want = _ray_blocked(pts, lambda d: g.ray_circle_distance(d, c, radius))
    pr = np.linalg.norm(pts, axis=1)
    got = np.asarray(g.circle_shadow(pts[:, 0], pts[:, 1], pr, g.circle_shadow_coefficients(c, radius)))
    assert want.sum() > 5
    assert (want != got).sum() <= 2
