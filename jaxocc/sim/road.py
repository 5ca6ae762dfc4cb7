"""The ego lane's reference line: Frenet (s, l) <-> world (x, y), and the road raster.

A straight road runs along +x from the origin. A curved road is a left-turning arc of radius R
about the centre of curvature (0, R), starting at the origin heading +x.
"""
from __future__ import annotations

import jax.numpy as jnp

from jaxocc.sim.scenes import SceneLayout

# Road-raster values.
OFFROAD = 0.0
SIDEWALK = 0.5
CROSSWALK = 0.75
ROAD = 1.0


def curvature_centre(layout: SceneLayout) -> jnp.ndarray:
    """World position (2,) of the curved road's centre of curvature."""
    return jnp.stack([jnp.zeros_like(layout.road.curve_radius), jnp.asarray(layout.road.curve_radius)])


def frenet_to_world(s, l, layout: SceneLayout):
    """World (x, y, yaw) of the point at arc length s (m) and left offset l (m).

    yaw (rad) is the heading of the centre line at s. Shapes broadcast.
    """
    if not layout.road.curved:
        s = jnp.asarray(s)
        return s, jnp.broadcast_to(jnp.asarray(l), s.shape), jnp.zeros_like(s)
    radius = layout.road.curve_radius
    yaw = s / radius
    r = radius - l
    return r * jnp.sin(yaw), radius - r * jnp.cos(yaw), yaw


def lateral_offset(x, y, layout: SceneLayout):
    """Frenet l (m) of world points (x, y): signed distance to the left of the centre line."""
    if not layout.road.curved:
        return y
    radius = layout.road.curve_radius
    return radius - jnp.sqrt(x * x + (y - radius) ** 2)


def road_raster(x, y, layout: SceneLayout):
    """Raster value (OFFROAD / SIDEWALK / CROSSWALK / ROAD) at world points (x, y)."""
    l = lateral_offset(x, y, layout)
    on_road = (l >= layout.road.right_edge) & (l <= layout.road.left_edge)
    value = jnp.where(on_road, ROAD, OFFROAD)
    # A zero sidewalk width gives empty bands.
    right_walk = (l < layout.road.right_edge) & (l >= layout.road.right_edge - layout.road.sidewalk_width)
    left_walk = (l > layout.road.left_edge) & (l <= layout.road.left_edge + layout.road.sidewalk_width)
    value = jnp.where(right_walk | left_walk, SIDEWALK, value)
    if layout.crosswalk is not None:
        # On a straight road s == x.
        in_walk = jnp.abs(x - layout.crosswalk.s) <= 0.5 * layout.crosswalk.width
        value = jnp.where(on_road & in_walk, CROSSWALK, value)
    return value


def world_to_frenet(x, y, yaw, layout: SceneLayout):
    """Frenet (s, l, heading relative to the lane) of a world pose (x, y, yaw rad).

    The inverse of `frenet_to_world` (for the curved road, for s in [-R/2, 2 pi R - R/2)).
    """
    if not layout.road.curved:
        return jnp.asarray(x), jnp.asarray(y), jnp.asarray(yaw)
    radius = layout.road.curve_radius
    angle = jnp.arctan2(x, radius - y)
    s = radius * jnp.where(angle < -0.5, angle + 2 * jnp.pi, angle)
    return s, lateral_offset(x, y, layout), yaw - s / radius
