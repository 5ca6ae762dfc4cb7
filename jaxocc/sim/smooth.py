"""The smooth mode's relaxations of the simulator's hard steps, as functions of a temperature T (m).

Each hard test "x <= 0" (x a signed distance in m) becomes the probability sigmoid(-x / T); at
T = 0 it is the hard test exactly (`soft_leq0` selects it), so the smooth code path at T = 0
equals the hard simulator. Used by the env (`jaxocc.sim.collision`, `jaxocc.sim.observation`) when `EnvParams.smooth` is set:

- collision: the signed gap between the ego box and each obstacle (negative when they overlap;
  `geometry.box_box_separation` for boxes)
  gives a per-obstacle probability; they combine as independent events into a per-sub-step
  collision probability, and sub-steps into the step's (`collision_probability`);
- visibility: each shadow test (a conjunction of half-planes, OR the point inside the obstacle)
  becomes products of sigmoids of margins in m (`hidden_probability`);
- occupancy: the sigmoid of a cell centre's distance to each obstacle's surface, less half a
  cell, on the side facing the LIDAR and unless another obstacle hides it (`occupancy_probability`);
- the road raster: each band edge a sigmoid of the signed distance to it (`road_raster`).

All square roots and divisions are guarded, so gradients are finite everywhere (tested).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxocc.sim import geometry, road
from jaxocc.sim.geometry import safe_norm

_TINY = 1e-6


def hard_or_soft(params, hard, soft):
    """The smooth-mode fork, written once: `hard` unless params.smooth; in the smooth mode the
    value of `soft()` (a callable, so the hard mode never traces it) where the temperature is > 0,
    and `hard` at temperature 0."""
    if not params.smooth:
        return hard
    return jnp.where(params.temperature > 0, soft(), hard)


def soft_leq0(x, temperature):
    """P(x <= 0): sigmoid(-x / T) for T > 0, the indicator (as float) for T = 0."""
    t = jnp.maximum(temperature, _TINY)
    return jnp.where(temperature > 0, jax.nn.sigmoid(-x / t), (x <= 0).astype(jnp.float32))


def soft_or(probs, axis=0):
    """P(any) of independent events with probabilities `probs` along `axis` (static size).

    The product is written out: jnp.prod's gradient divides by the factors, NaN where one is 0.
    """
    probs = jnp.moveaxis(probs, axis, 0)
    none = jnp.ones(probs.shape[1:], probs.dtype)
    for i in range(probs.shape[0]):
        none = none * (1.0 - probs[i])
    return 1.0 - none


def collision_probability(box, obstacles, temperature):
    """P(the ego box (5,) touches any obstacle) (`ogm.Obstacles`, world frame), obstacles independent."""
    p = [obstacles.ped_on * soft_leq0(geometry.box_circle_gap(box, obstacles.ped_centres, obstacles.ped_radius), temperature)]
    if obstacles.barrier_radii.shape[0]:
        p.append(soft_leq0(geometry.box_circle_gap(box, obstacles.barrier_centres, obstacles.barrier_radii), temperature))
    if obstacles.boxes.shape[0]:
        gaps = jax.vmap(geometry.box_box_separation, in_axes=(None, 0))(box, obstacles.boxes)
        p.append(obstacles.box_on * soft_leq0(gaps, temperature))
    return soft_or(jnp.concatenate([jnp.ravel(q) for q in p]))


# ---------------------------------------------------------------------------- visibility
def circle_hidden(px, py, centre, radius, temperature):
    """P(point (px, py) is hidden from the origin by the disc): soft `geometry.circle_shadow`."""
    pr = safe_norm(px, py)
    d = safe_norm(centre[0], centre[1])
    k = jnp.sqrt(jnp.maximum(d * d - radius * radius, _TINY))
    dot = px * centre[0] + py * centre[1]
    # behind: the projection of C on P's direction beyond the tangent length, and P beyond the chord
    behind1 = soft_leq0(k - dot / jnp.maximum(pr, _TINY), temperature)
    behind2 = soft_leq0((k * k - dot) / jnp.maximum(d, _TINY), temperature)
    inside = soft_leq0(safe_norm(px - centre[0], py - centre[1]) - radius, temperature)
    origin_inside = soft_leq0(d - radius, temperature)
    return soft_or(jnp.stack([behind1 * behind2, inside, jnp.broadcast_to(origin_inside, inside.shape)]))


def box_hidden(px, py, box, temperature):
    """P(point (px, py) is hidden from the origin by box (5,)): soft `geometry.box_shadow`."""
    e1x, e1y, e2x, e2y = (geometry.box_shadow_coefficients(box)[i] for i in range(4))
    pr = jnp.maximum(safe_norm(px, py), _TINY)
    chord = jnp.maximum(safe_norm(e2x - e1x, e2y - e1y), _TINY)
    w1 = soft_leq0(-(e1x * py - e1y * px) / pr, temperature)
    w2 = soft_leq0(-(px * e2y - py * e2x) / pr, temperature)
    beyond = soft_leq0(((e2x - e1x) * (py - e1y) - (e2y - e1y) * (px - e1x)) / chord, temperature)
    inside = soft_leq0(geometry.box_point_distance(box, px, py), temperature)
    origin_inside = soft_leq0(geometry.box_point_distance(box, 0.0, 0.0), temperature)
    return soft_or(jnp.stack([w1 * w2 * beyond, inside, jnp.broadcast_to(origin_inside, inside.shape)]))


def per_obstacle_hidden(px, py, obstacles, temperature):
    """(k, ...) P(hidden) by each obstacle (pedestrians, barriers, boxes; absent ones 0)."""
    out = []
    for i in range(obstacles.ped_centres.shape[0]):
        h = circle_hidden(px, py, obstacles.ped_centres[i], obstacles.ped_radius, temperature)
        out.append(obstacles.ped_on[i] * h)
    for i in range(obstacles.barrier_radii.shape[0]):
        out.append(circle_hidden(px, py, obstacles.barrier_centres[i], obstacles.barrier_radii[i], temperature))
    for i in range(obstacles.boxes.shape[0]):
        out.append(obstacles.box_on[i] * box_hidden(px, py, obstacles.boxes[i], temperature))
    return jnp.stack(out) if out else jnp.zeros((0,) + jnp.shape(px))


def per_obstacle_distance(px, py, obstacles):
    """(k, ...) signed distance (m) of points to each obstacle's surface, in the order above."""
    out = []
    for i in range(obstacles.ped_centres.shape[0]):
        c = obstacles.ped_centres[i]
        out.append(safe_norm(px - c[0], py - c[1]) - obstacles.ped_radius)
    for i in range(obstacles.barrier_radii.shape[0]):
        c = obstacles.barrier_centres[i]
        out.append(safe_norm(px - c[0], py - c[1]) - obstacles.barrier_radii[i])
    for i in range(obstacles.boxes.shape[0]):
        out.append(geometry.box_point_distance(obstacles.boxes[i], px, py))
    return jnp.stack(out) if out else jnp.zeros((0,) + jnp.shape(px))


def presence(obstacles):
    """(k,) float: whether each obstacle (in the order above) is there."""
    return jnp.concatenate([obstacles.ped_on.astype(jnp.float32), jnp.ones(obstacles.barrier_radii.shape),
                            obstacles.box_on.astype(jnp.float32)])


def hidden_probability(px, py, obstacles, temperature):
    """P(hidden) of points by any obstacle (LIDAR frame)."""
    return soft_or(per_obstacle_hidden(px, py, obstacles, temperature))


def occupancy_probability(px, py, obstacles, resolution, temperature):
    """P(occupied) of cells centred at (px, py): within half a cell of an obstacle's surface, on
    the side facing the LIDAR (the point a cell nearer the LIDAR is not in the obstacle's own
    shadow), and not hidden by another obstacle."""
    hidden = per_obstacle_hidden(px, py, obstacles, temperature)
    shell = jnp.abs(per_obstacle_distance(px, py, obstacles)) - 0.5 * resolution
    near = presence(obstacles)[:, None, None] * soft_leq0(shell, temperature)
    pr = jnp.maximum(safe_norm(px, py), resolution)
    lift = 1.0 - resolution / pr  # one cell towards the LIDAR
    facing = 1.0 - per_obstacle_hidden(px * lift, py * lift, obstacles, temperature)
    k = hidden.shape[0]
    seen = []
    for i in range(k):
        others = jnp.concatenate([hidden[:i], hidden[i + 1:]])
        seen.append(near[i] * facing[i] * (1.0 - soft_or(others)) if k > 1 else near[i] * facing[i])
    return soft_or(jnp.stack(seen)) if seen else jnp.zeros(jnp.shape(px))


# ---------------------------------------------------------------------------- road raster
def road_raster(x, y, layout, temperature):
    """Soft `road.road_raster` at world points (x, y): each band edge a sigmoid of the signed
    distance to it, so the raster moves smoothly with the ego's pose."""
    l = road.lateral_offset(x, y, layout)
    inside_right = soft_leq0(layout.road.right_edge - l, temperature)
    inside_left = soft_leq0(l - layout.road.left_edge, temperature)
    on_road = inside_right * inside_left
    width = layout.road.sidewalk_width
    right_walk = (1.0 - inside_right) * soft_leq0(layout.road.right_edge - width - l, temperature)
    left_walk = (1.0 - inside_left) * soft_leq0(l - layout.road.left_edge - width, temperature)
    walk = jnp.where(width > 0, right_walk + left_walk, 0.0)
    value = road.ROAD * on_road + road.SIDEWALK * walk
    if layout.crosswalk is not None:
        in_walk = soft_leq0(jnp.abs(x - layout.crosswalk.s) - 0.5 * layout.crosswalk.width, temperature)
        value = value - (road.ROAD - road.CROSSWALK) * on_road * in_walk
    return value
