"""The ray-cast occupancy grid map (OGM), in the ego frame.

The grid is `size x size` cells of `resolution` m. Row 0 is the farthest ahead and column 0 the
farthest left; the ego sits `behind` m above the bottom edge, on the centre column line.

The LIDAR sits at the ego's centre. The OGM is that of an ideal LIDAR (unlimited angular
resolution), with rays cast exactly and analytically against the few obstacles:

- a cell is UNKNOWN if the ray from the LIDAR to its centre is blocked by an obstacle (its centre
  lies in that obstacle's shadow: `geometry.circle_shadow`, `geometry.box_shadow`), or its centre
  is beyond `max_range`;
- it is OCCUPIED if it holds a visible point of an obstacle's surface. Each obstacle's surface is
  sampled (the outline of a box, the arc of a circle that faces the LIDAR), and a sample is
  visible when the ray to it is not blocked. A pedestrian smaller than a cell, or a wall seen at
  a grazing angle, is therefore never missed;
- it is FREE otherwise.

`scan` gives the same scene as a finite LIDAR of `n_beams` beams (hit distances), used for
rendering and for checks against the OGM.
"""
from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxocc.checks import POSITIVE, POSITIVE_INT, Range, check, check_fields
from jaxocc.sim import fusion, geometry

FREE = 0.0
UNKNOWN = 0.5
OCCUPIED = 1.0
_SAMPLES = Range(2, integer=True)  # beams and surface samples


@struct.dataclass
class GridParams:
    """OGM geometry. All but max_range are static: they fix the grid's constant tables, so
    changing them recompiles."""

    size: int = struct.field(pytree_node=False, default=32)  # cells per side
    resolution: float = struct.field(pytree_node=False, default=1.5)  # m per cell
    behind: float = struct.field(pytree_node=False, default=6.0)  # m of the grid behind the ego
    n_beams: int = struct.field(pytree_node=False, default=720)  # beams of `scan` (rendering)
    box_samples: int = struct.field(pytree_node=False, default=32)  # surface samples per box
    ped_samples: int = struct.field(pytree_node=False, default=5)  # per pedestrian
    barrier_samples: int = struct.field(pytree_node=False, default=96)  # along the barrier
    max_range: float = 50.0  # LIDAR range, m

    def validate(self) -> None:
        """Raise ValueError naming a field out of its range (a traced max_range passes)."""
        check_fields(self, dict(size=POSITIVE_INT, n_beams=_SAMPLES, box_samples=_SAMPLES, ped_samples=_SAMPLES,
                                barrier_samples=_SAMPLES, resolution=POSITIVE, max_range=POSITIVE), "grid.")
        check("grid.behind", self.behind, Range(0.0, self.size * self.resolution, open_high=True))

    @property
    def ahead(self):
        """How far ahead of the ego's centre the grid reaches (m)."""
        return self.size * self.resolution - self.behind


class CellGeometry(NamedTuple):
    """Per-cell constants, each (size, size)."""

    x: jnp.ndarray  # cell centre, ego frame, forward (m)
    y: jnp.ndarray  # cell centre, ego frame, left (m)
    r_centre: jnp.ndarray  # range of the centre (m)


@functools.lru_cache(maxsize=16)
def beam_directions(n_beams: int) -> np.ndarray:
    """Unit directions (n_beams, 2) in the ego frame; beam b points at -pi + (b + 1/2) 2pi/B."""
    angles = -np.pi + (np.arange(n_beams) + 0.5) * (2 * np.pi / n_beams)
    return np.stack([np.cos(angles), np.sin(angles)], axis=-1).astype(np.float32)


@functools.lru_cache(maxsize=16)
def _cell_geometry(size: int, res: float, behind: float) -> CellGeometry:
    idx = np.arange(size) + 0.5
    x = (size - idx)[:, None] * res - behind + np.zeros((1, size))
    y = (0.5 * size - idx)[None, :] * res + np.zeros((size, 1))
    f32 = np.float32
    return CellGeometry(x=x.astype(f32), y=y.astype(f32), r_centre=np.hypot(x, y).astype(f32))


def cell_geometry(grid: GridParams) -> CellGeometry:
    """The constant cell centres (ego frame) and their ranges (numpy, built once per grid).

    They are compile-time constants; computing them in the traced program instead lets XLA fuse
    the trigonometry into every batched consumer and redo it per environment.
    """
    return _cell_geometry(grid.size, float(grid.resolution), float(grid.behind))


class Obstacles(NamedTuple):
    """The scene's obstacles in one frame. Counts are static; `*_on` masks say which are there."""

    ped_centres: jnp.ndarray  # (n, 2) m
    ped_radius: jnp.ndarray  # () m
    ped_on: jnp.ndarray  # (n,) bool
    boxes: jnp.ndarray  # (m, 5), see geometry
    box_on: jnp.ndarray  # (m,) bool
    barrier_centres: jnp.ndarray  # (k, 2) m, k in {0, 1}: solid discs
    barrier_radii: jnp.ndarray  # (k,) m

    def in_frame(self, ox, oy, yaw) -> "Obstacles":
        """The same obstacles in the frame with origin (ox, oy) and heading yaw."""

        def points(p):
            return jnp.stack(geometry.to_frame(p[:, 0], p[:, 1], ox, oy, yaw), axis=-1)

        return self._replace(
            ped_centres=points(self.ped_centres),
            boxes=geometry.box_in_frame(self.boxes, ox, oy, yaw),
            barrier_centres=points(self.barrier_centres),
        )


def shadow_coefficients(obs: Obstacles):
    """Per-obstacle shadow coefficients: discs (n + k, 6) and boxes (m, 11), and their masks.

    They are materialised (`fusion.materialise`) so the per-point tests only read them.
    """
    radii = jnp.concatenate([jnp.broadcast_to(obs.ped_radius, obs.ped_on.shape), obs.barrier_radii])
    centres = jnp.concatenate([obs.ped_centres, obs.barrier_centres])
    discs = jax.vmap(geometry.circle_shadow_coefficients)(centres, radii)
    disc_on = jnp.concatenate([obs.ped_on, jnp.ones(obs.barrier_radii.shape, bool)])
    boxes = jax.vmap(geometry.box_shadow_coefficients)(obs.boxes)
    return fusion.materialise(discs, disc_on, boxes, obs.box_on)


def hidden(px, py, shadows):
    """Bool, shape of px: whether the ray from the origin to each point (px, py) is blocked by an
    obstacle; `shadows` comes from `shadow_coefficients`."""
    discs, disc_on, boxes, box_on = shadows
    pr = jnp.sqrt(px * px + py * py)
    out = jnp.zeros(jnp.shape(px), bool)
    for i in range(discs.shape[0]):
        out = out | (disc_on[i] & geometry.circle_shadow(px, py, pr, discs[i]))
    for i in range(boxes.shape[0]):
        out = out | (box_on[i] & geometry.box_shadow(px, py, boxes[i]))
    return out


def surface_samples(obs: Obstacles, grid: GridParams):
    """Points (K, 2) on the obstacles' surfaces, and whether each belongs to a present obstacle."""
    pts, on = [], []
    for i in range(obs.ped_centres.shape[0]):
        pts.append(geometry.facing_arc(obs.ped_centres[i], obs.ped_radius, grid.ped_samples, grid.max_range))
        on.append(jnp.broadcast_to(obs.ped_on[i], (grid.ped_samples,)))
    for i in range(obs.boxes.shape[0]):
        pts.append(geometry.box_outline(obs.boxes[i], grid.box_samples))
        on.append(jnp.broadcast_to(obs.box_on[i], (grid.box_samples,)))
    for i in range(obs.barrier_radii.shape[0]):
        arc = geometry.facing_arc(obs.barrier_centres[i], obs.barrier_radii[i], grid.barrier_samples, grid.max_range)
        pts.append(arc)
        on.append(jnp.ones((grid.barrier_samples,), bool))
    if not pts:
        return jnp.zeros((0, 2)), jnp.zeros((0,), bool)
    return jnp.concatenate(pts), jnp.concatenate(on)


# Surface samples are tested for visibility this far in front of the surface (m), so the
# obstacle they lie on does not hide them.
_SURFACE_LIFT = 0.02


def occupied_cells(obs: Obstacles, grid: GridParams, shadows):
    """Bool (size, size): cells that hold a visible surface sample within max_range."""
    n, res = grid.size, grid.resolution
    pts, on = surface_samples(obs, grid)
    dist = jnp.sqrt(jnp.sum(pts * pts, axis=-1))
    lifted = pts * (1.0 - _SURFACE_LIFT / jnp.maximum(dist, _SURFACE_LIFT))[:, None]
    visible = on & (dist <= grid.max_range) & ~hidden(lifted[:, 0], lifted[:, 1], shadows)
    row = jnp.floor((grid.ahead - pts[:, 0]) / res).astype(jnp.int32)
    col = jnp.floor((0.5 * n * res - pts[:, 1]) / res).astype(jnp.int32)
    inside = visible & (row >= 0) & (row < n) & (col >= 0) & (col < n)
    flat = jnp.where(inside, row * n + col, n * n)  # n * n collects the rest
    return jnp.zeros(n * n + 1, bool).at[flat].set(True)[: n * n].reshape(n, n)


def occupancy_grid(obs: Obstacles, grid: GridParams):
    """The OGM (size, size) of FREE / OCCUPIED / UNKNOWN; obstacles in the LIDAR frame."""
    cells = cell_geometry(grid)
    shadows = shadow_coefficients(obs)
    unknown = hidden(cells.x, cells.y, shadows) | (cells.r_centre > grid.max_range)
    return jnp.where(occupied_cells(obs, grid, shadows), OCCUPIED, jnp.where(unknown, UNKNOWN, FREE))


def scan(obs: Obstacles, n_beams: int, max_range):
    """A finite LIDAR scan: hit distance (n_beams,) per beam, inf where nothing is hit in range.

    Beam b points at -pi + (b + 1/2) 2 pi / n_beams in the LIDAR frame.
    """
    dirs = jnp.asarray(beam_directions(n_beams))
    dist = jnp.full((n_beams,), jnp.inf)
    if obs.ped_centres.shape[0]:
        radii = jnp.broadcast_to(obs.ped_radius, obs.ped_on.shape)
        d = jax.vmap(geometry.ray_circle_distance, in_axes=(None, 0, 0))(dirs, obs.ped_centres, radii)
        dist = jnp.minimum(dist, jnp.where(obs.ped_on[:, None], d, jnp.inf).min(0))
    if obs.boxes.shape[0]:
        d = jax.vmap(geometry.ray_box_distance, in_axes=(None, 0))(dirs, obs.boxes)
        dist = jnp.minimum(dist, jnp.where(obs.box_on[:, None], d, jnp.inf).min(0))
    if obs.barrier_radii.shape[0]:
        d = jax.vmap(geometry.ray_circle_distance, in_axes=(None, 0, 0))(
            dirs, obs.barrier_centres, obs.barrier_radii
        )
        dist = jnp.minimum(dist, d.min(0))
    return jnp.where(dist <= max_range, dist, jnp.inf)
