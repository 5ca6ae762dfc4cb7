"""2D geometry: oriented boxes, circles, and rays from the origin.

A box is an array (..., 5): centre x, centre y, yaw (rad), half length (along yaw), half width (m).
A circle is a centre (..., 2) and a radius (...). Rays start at the origin with unit directions
(B, 2); distances are in m and `jnp.inf` means no hit.
"""
from __future__ import annotations

import jax.numpy as jnp

_EPS = 1e-9


def safe_norm(x, y, tiny=1e-6):
    """sqrt(x^2 + y^2), with a finite gradient (0) at the origin."""
    sq = x * x + y * y
    return jnp.where(sq > tiny * tiny, jnp.sqrt(jnp.maximum(sq, tiny * tiny)), 0.0)


def to_frame(x, y, ox, oy, yaw):
    """World points (x, y) in the frame with origin (ox, oy) and heading yaw."""
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    dx, dy = x - ox, y - oy
    return c * dx + s * dy, -s * dx + c * dy


def from_frame(x, y, ox, oy, yaw):
    """Points (x, y) of the frame (ox, oy, yaw) in world coordinates."""
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    return ox + c * x - s * y, oy + s * x + c * y


def box_in_frame(box, ox, oy, yaw):
    """The box (5,) expressed in the frame (ox, oy, yaw)."""
    x, y = to_frame(box[..., 0], box[..., 1], ox, oy, yaw)
    return jnp.stack([x, y, box[..., 2] - yaw, box[..., 3], box[..., 4]], axis=-1)


def box_corners(box):
    """Corners (..., 4, 2) of boxes (..., 5), counter-clockwise from front-left."""
    sx = jnp.array([1.0, -1.0, -1.0, 1.0])
    sy = jnp.array([1.0, 1.0, -1.0, -1.0])
    lx = sx * box[..., 3:4]
    ly = sy * box[..., 4:5]
    x, y = from_frame(lx, ly, box[..., 0:1], box[..., 1:2], box[..., 2:3])
    return jnp.stack([x, y], axis=-1)


def box_box_separation(a, b):
    """The largest gap (m) between boxes a and b (5,) along the separating axes: <= 0 exactly
    when they overlap."""
    d = b[:2] - a[:2]
    axes_a = jnp.array([[jnp.cos(a[2]), jnp.sin(a[2])], [-jnp.sin(a[2]), jnp.cos(a[2])]])
    axes_b = jnp.array([[jnp.cos(b[2]), jnp.sin(b[2])], [-jnp.sin(b[2]), jnp.cos(b[2])]])
    axes = jnp.concatenate([axes_a, axes_b])  # (4, 2)
    ra = a[3] * jnp.abs(axes @ axes_a[0]) + a[4] * jnp.abs(axes @ axes_a[1])
    rb = b[3] * jnp.abs(axes @ axes_b[0]) + b[4] * jnp.abs(axes @ axes_b[1])
    return jnp.max(jnp.abs(axes @ d) - (ra + rb))


def box_box_overlap(a, b):
    """Whether boxes a and b (5,) overlap, by the separating-axis test."""
    # For finite floats x - y <= 0 exactly when x <= y, so this is the per-axis test.
    return box_box_separation(a, b) <= 0.0


def box_circle_overlap(box, centre, radius):
    """Whether box (5,) overlaps the circles with centres (..., 2) and radii (...)."""
    x, y = to_frame(centre[..., 0], centre[..., 1], box[0], box[1], box[2])
    dx = jnp.maximum(jnp.abs(x) - box[3], 0.0)
    dy = jnp.maximum(jnp.abs(y) - box[4], 0.0)
    return dx * dx + dy * dy <= radius * radius


def box_point_distance(box, px, py):
    """Signed distance (m) from points (px, py) to box (5,): negative inside."""
    x, y = to_frame(px, py, box[0], box[1], box[2])
    qx, qy = jnp.abs(x) - box[3], jnp.abs(y) - box[4]
    outside = safe_norm(jnp.maximum(qx, 0.0), jnp.maximum(qy, 0.0))
    return outside + jnp.minimum(jnp.maximum(qx, qy), 0.0)


def box_circle_gap(box, centre, radius):
    """Signed gap (m) between box (5,) and circles (..., 2), (...): <= 0 exactly when they overlap
    (as `box_circle_overlap`)."""
    return box_point_distance(box, centre[..., 0], centre[..., 1]) - radius


def ray_circle_distance(dirs, centre, radius):
    """Distance (B,) along unit rays (B, 2) from the origin to the circle, inf if missed.

    A ray starting inside the circle hits at distance 0.
    """
    b = dirs @ centre
    c = centre @ centre - radius * radius
    disc = b * b - c
    t = b - jnp.sqrt(jnp.maximum(disc, 0.0))
    hit = (disc >= 0.0) & (t >= 0.0)
    return jnp.where(c <= 0.0, 0.0, jnp.where(hit, t, jnp.inf))


def ray_box_distance(dirs, box):
    """Distance (B,) along unit rays (B, 2) from the origin to box (5,), inf if missed (slab test)."""
    c, s = jnp.cos(box[2]), jnp.sin(box[2])
    # Ray origin and directions in the box frame.
    ox = -(c * box[0] + s * box[1])
    oy = -(-s * box[0] + c * box[1])
    dx = c * dirs[:, 0] + s * dirs[:, 1]
    dy = -s * dirs[:, 0] + c * dirs[:, 1]
    inv_x = 1.0 / jnp.where(jnp.abs(dx) < _EPS, _EPS, dx)
    inv_y = 1.0 / jnp.where(jnp.abs(dy) < _EPS, _EPS, dy)
    tx1, tx2 = (-box[3] - ox) * inv_x, (box[3] - ox) * inv_x
    ty1, ty2 = (-box[4] - oy) * inv_y, (box[4] - oy) * inv_y
    t_near = jnp.maximum(jnp.minimum(tx1, tx2), jnp.minimum(ty1, ty2))
    t_far = jnp.minimum(jnp.maximum(tx1, tx2), jnp.maximum(ty1, ty2))
    hit = (t_near <= t_far) & (t_far >= 0.0)
    return jnp.where(hit, jnp.maximum(t_near, 0.0), jnp.inf)


# Shadows. Each obstacle's shadow test is split in two: a few coefficients computed once per
# obstacle (with any trigonometry), and a per-point test that only multiplies, adds and compares.


def circle_shadow_coefficients(centre, radius):
    """Coefficients (6,) of the disc's shadow: cx, cy, sqrt(k2), k2, r^2 - d^2, origin inside."""
    d2 = centre @ centre
    k2 = jnp.maximum(d2 - radius * radius, 0.0)
    return jnp.stack([centre[0], centre[1], jnp.sqrt(k2), k2, radius * radius - d2, (k2 <= 0.0) * 1.0])


def circle_shadow(px, py, pr, coef):
    """Whether points P (px, py, |P| = pr) are hidden from the origin by a disc.

    Exactly: the segment from the origin to P meets the disc. That is P inside the disc, or P in
    the wedge of the two tangents and beyond their chord. Everything is hidden when the origin is
    inside the disc. `coef` comes from `circle_shadow_coefficients`.
    """
    dot = px * coef[0] + py * coef[1]
    behind = (dot >= pr * coef[2]) & (dot >= coef[3])
    inside = pr * pr - 2.0 * dot <= coef[4]
    return behind | inside | (coef[5] > 0.0)


def box_shadow_coefficients(box):
    """Coefficients (11,) of the box's shadow: silhouette corners e1 (CW-most) and e2, cos and sin
    of its yaw, its centre, half sizes, and whether the origin is inside it."""
    corners = box_corners(box)  # (4, 2)
    u = box[:2]
    rel = jnp.arctan2(u[0] * corners[:, 1] - u[1] * corners[:, 0], corners @ u)
    e1 = corners[jnp.argmin(rel)]  # clockwise-most
    e2 = corners[jnp.argmax(rel)]  # counter-clockwise-most
    ox, oy = to_frame(0.0, 0.0, box[0], box[1], box[2])
    origin_inside = (jnp.abs(ox) <= box[3]) & (jnp.abs(oy) <= box[4])
    return jnp.concatenate(
        [e1, e2, jnp.stack([jnp.cos(box[2]), jnp.sin(box[2])]), box[:2], box[3:5], origin_inside[None] * 1.0]
    )


def box_shadow(px, py, coef):
    """Whether points (px, py) are hidden from the origin by a box.

    Exactly: the segment from the origin to the point meets the box. That is the point inside the
    box, or in the wedge of the box's two silhouette corners and beyond the chord joining them.
    Everything is hidden when the origin is inside the box. `coef` comes from
    `box_shadow_coefficients`.
    """
    e1x, e1y, e2x, e2y, c, s, bx, by, hl, hw, origin_inside = (coef[i] for i in range(11))
    in_wedge = (e1x * py - e1y * px >= 0.0) & (px * e2y - py * e2x >= 0.0)
    beyond = (e2x - e1x) * (py - e1y) - (e2y - e1y) * (px - e1x) < 0.0
    dx, dy = px - bx, py - by
    inside = (jnp.abs(c * dx + s * dy) <= hl) & (jnp.abs(c * dy - s * dx) <= hw)
    return (in_wedge & beyond) | inside | (origin_inside > 0.0)


def box_outline(box, k: int):
    """k points (k, 2) spread evenly along the perimeter of box (5,)."""
    hl, hw = box[3], box[4]
    u = (jnp.arange(k) + 0.5) / k * 4.0 * (hl + hw)  # arc length from the front-right corner
    e1, e2, e3 = 2 * hw, 2 * hw + 2 * hl, 4 * hw + 2 * hl
    x = jnp.where(u < e1, hl, jnp.where(u < e2, hl - (u - e1), jnp.where(u < e3, -hl, -hl + (u - e3))))
    y = jnp.where(u < e1, -hw + u, jnp.where(u < e2, hw, jnp.where(u < e3, hw - (u - e2), -hw)))
    px, py = from_frame(x, y, box[0], box[1], box[2])
    return jnp.stack([px, py], axis=-1)


def facing_arc(centre, radius, k: int, max_range):
    """k points (k, 2) on the part of the circle that faces the origin and lies within max_range.

    That arc runs between the tangent points seen from the origin, cut where the circle leaves
    max_range. The origin must lie outside the circle.
    """
    d = jnp.sqrt(centre @ centre)
    towards = jnp.arctan2(-centre[1], -centre[0])
    tangent = jnp.arccos(jnp.clip(radius / d, -1.0, 1.0))
    in_range = jnp.arccos(jnp.clip((d * d + radius * radius - max_range**2) / (2 * d * radius), -1.0, 1.0))
    half = jnp.minimum(tangent, in_range)
    phi = towards + half * jnp.linspace(-1.0, 1.0, k)
    return centre + radius * jnp.stack([jnp.cos(phi), jnp.sin(phi)], axis=-1)
