"""Actors and obstacles of a scene: pedestrians, the parked occluder, the barrier, the stopped car.

Everything is placed from the `SceneLayout` and the difficulty (1..5, a traced int).

Pedestrians appear at a random time t0 at a random point on the sidewalk behind the occluder,
walk along it to a random point of the crosswalk, then cross the whole road at constant speed and
keep going `ped_far_margin` past the far edge, where they stop. Their path is two straight legs.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from jaxocc.sim import geometry, road
from jaxocc.sim.scenes import SceneLayout


@struct.dataclass
class Pedestrians:
    """n pedestrians: waypoints (n, 3, 2) world m, appearance time t0 (n,) s, speed (n,) m/s."""

    waypoints: jnp.ndarray
    t0: jnp.ndarray
    speed: jnp.ndarray


def per_difficulty(values, difficulty):
    """values[difficulty - 1] of a 5-tuple, for a traced int difficulty in 1..5."""
    return jnp.stack([jnp.asarray(v, jnp.float32) for v in values])[difficulty - 1]


def _uniform(key, shape, bounds):
    lo, hi = bounds
    return lo + (hi - lo) * jax.random.uniform(key, shape)


def occluder_box(layout: SceneLayout, difficulty) -> jnp.ndarray:
    """Box (5,) of the parked occluder at the crossing's corner, right of the road."""
    gap = per_difficulty(layout.occluder.gap, difficulty)
    s = layout.occluder.end_s - 0.5 * layout.occluder.length
    l = layout.road.right_edge - gap - 0.5 * layout.occluder.width
    x, y, yaw = road.frenet_to_world(jnp.asarray(s, jnp.float32), l, layout)
    return jnp.stack([x, y, yaw, 0.5 * layout.occluder.length, 0.5 * layout.occluder.width])


def barrier_circle(layout: SceneLayout, difficulty):
    """The barrier along the inside of the curve: a solid disc (centre (2,), radius) about the
    centre of curvature, its rim `barrier_gap` inside the road's inner edge."""
    gap = per_difficulty(layout.barrier.gap, difficulty)
    radius = layout.road.curve_radius - layout.road.left_edge - gap
    return road.curvature_centre(layout), radius


def sample_pedestrians(key, layout: SceneLayout, difficulty) -> Pedestrians:
    """Random pedestrians for one episode (leading size layout.pedestrians.count; 0 where the
    scene has none)."""
    if layout.pedestrians is None:
        return Pedestrians(waypoints=jnp.zeros((0, 3, 2)), t0=jnp.zeros((0,)), speed=jnp.zeros((0,)))
    n = layout.pedestrians.count
    k_x, k_depth, k_cross, k_t0, k_speed = jax.random.split(key, 5)
    gap = per_difficulty(layout.occluder.gap, difficulty)
    back = layout.road.right_edge - gap - layout.occluder.width  # l of the occluder's far side
    start_s = _uniform(k_x, (n,), (layout.occluder.end_s - layout.occluder.length, layout.crosswalk.s))
    start_l = back - _uniform(k_depth, (n,), layout.pedestrians.spawn_depth_range)
    half_walk = 0.5 * layout.crosswalk.width - layout.pedestrians.radius
    cross_s = layout.crosswalk.s + _uniform(k_cross, (n,), (-half_walk, half_walk))
    end_l = layout.road.left_edge + layout.pedestrians.far_margin + jnp.zeros((n,))
    s = jnp.stack([start_s, cross_s, cross_s], axis=1)
    l = jnp.stack([start_l, start_l, end_l], axis=1)
    x, y, _ = road.frenet_to_world(s, l, layout)
    return Pedestrians(
        waypoints=jnp.stack([x, y], axis=-1),
        t0=_uniform(k_t0, (n,), layout.pedestrians.spawn_time_range),
        speed=_uniform(k_speed, (n,), layout.pedestrians.speed_range),
    )


def pedestrian_positions(peds: Pedestrians, t):
    """Centres (n, 2) and presence (n,) bool of the pedestrians at time t (s)."""
    p0, p1, p2 = peds.waypoints[:, 0], peds.waypoints[:, 1], peds.waypoints[:, 2]
    # safe_norm: a pedestrian whose legs have zero length (it stands still) keeps finite gradients.
    len1 = geometry.safe_norm(*(p1 - p0).T)
    len2 = geometry.safe_norm(*(p2 - p1).T)
    u = jnp.clip(peds.speed * (t - peds.t0), 0.0, len1 + len2)
    f1 = jnp.clip(u / jnp.maximum(len1, 1e-6), 0.0, 1.0)
    f2 = jnp.clip((u - len1) / jnp.maximum(len2, 1e-6), 0.0, 1.0)
    pos = p0 + (p1 - p0) * f1[:, None] + (p2 - p1) * f2[:, None]
    return pos, t >= peds.t0


def sample_stopped_vehicle(key, layout: SceneLayout):
    """Box (5,) of the stopped car in the ego lane, and whether it is there this episode."""
    k_on, k_s = jax.random.split(key)
    present = jax.random.uniform(k_on) < layout.stopped_vehicle.prob
    s = _uniform(k_s, (), layout.stopped_vehicle.s_range)
    x, y, yaw = road.frenet_to_world(s, 0.0, layout)
    box = jnp.stack([x, y, yaw, 0.5 * layout.stopped_vehicle.length, 0.5 * layout.stopped_vehicle.width])
    return box, present
