"""The ray-cast occupancy grid map (OGM), in the ego frame.

The grid is `size x size` cells of `resolution` m. Row 0 is the farthest ahead and column 0 the
farthest left; the ego sits `behind` m above the bottom edge, on the centre column line.

The LIDAR at the ego's centre casts `n_beams` rays over 360 degrees against the scene's circles and
boxes. Since the grid is in the ego frame, each cell's range and angular sector are constants of
the grid. A cell is then classified from the nearest hit over the beams of its sector (a
sparse-table range minimum, two look-ups per cell):

- UNKNOWN if its centre is beyond `max_range`, or a hit lies nearer than the cell (occluded);
- OCCUPIED if a hit lies within the cell's range band;
- FREE otherwise (every beam of its sector passes the cell).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from jaxocc import geometry

FREE = 0.0
UNKNOWN = 0.5
OCCUPIED = 1.0


@struct.dataclass
class GridParams:
    """OGM geometry. `size` and `n_beams` are static (they set array shapes)."""

    size: int = struct.field(pytree_node=False, default=32)  # cells per side
    n_beams: int = struct.field(pytree_node=False, default=512)  # LIDAR beams over 360 deg
    resolution: float = 1.5  # m per cell
    behind: float = 6.0  # m of the grid behind the ego's centre
    max_range: float = 50.0  # LIDAR range, m

    def validate(self) -> None:
        """Raise ValueError on a non-positive size, resolution, beam count or range."""
        if not isinstance(self.size, int) or self.size <= 0:
            raise ValueError(f"grid size must be a positive int, got {self.size!r}")
        if not isinstance(self.n_beams, int) or self.n_beams < 8:
            raise ValueError(f"n_beams must be an int >= 8, got {self.n_beams!r}")
        for name in ("resolution", "max_range"):
            value = getattr(self, name)
            if not isinstance(value, jax.core.Tracer) and not float(value) > 0:
                raise ValueError(f"grid {name} must be > 0 (m), got {value!r}")
        if not isinstance(self.behind, jax.core.Tracer) and float(self.behind) < 0:
            raise ValueError(f"grid behind must be >= 0 (m), got {self.behind!r}")

    @property
    def ahead(self):
        """How far ahead of the ego's centre the grid reaches (m)."""
        return self.size * self.resolution - self.behind


class CellGeometry(NamedTuple):
    """Per-cell constants, each (size, size)."""

    x: jnp.ndarray  # cell centre, ego frame, forward (m)
    y: jnp.ndarray  # cell centre, ego frame, left (m)
    r_centre: jnp.ndarray  # range of the centre (m)
    r_near: jnp.ndarray  # range of the nearest point of the cell (m)
    r_far: jnp.ndarray  # range of the farthest corner (m)
    first_beam: jnp.ndarray  # int32, first beam of the cell's sector
    last_query: jnp.ndarray  # int32, start of the second sparse-table window
    level: jnp.ndarray  # int32, sparse-table level
    holds_sensor: jnp.ndarray  # bool, the cell contains the LIDAR


def n_levels(n_beams: int) -> int:
    """Sparse-table levels needed for windows of up to n_beams beams."""
    return int(math.ceil(math.log2(n_beams))) + 1


def beam_directions(n_beams: int) -> jnp.ndarray:
    """Unit directions (n_beams, 2) in the ego frame; beam b points at -pi + (b + 1/2) 2pi/B."""
    angles = -jnp.pi + (jnp.arange(n_beams) + 0.5) * (2 * jnp.pi / n_beams)
    return jnp.stack([jnp.cos(angles), jnp.sin(angles)], axis=-1)


def cell_geometry(grid: GridParams) -> CellGeometry:
    """The constant per-cell ranges and beam sectors of the grid."""
    n, res = grid.size, grid.resolution
    idx = jnp.arange(n) + 0.5
    x = (n - idx)[:, None] * res - grid.behind + jnp.zeros((1, n))
    y = (0.5 * n - idx)[None, :] * res + jnp.zeros((n, 1))
    half = 0.5 * res
    cx = x[..., None] + half * jnp.array([1.0, -1.0, -1.0, 1.0])
    cy = y[..., None] + half * jnp.array([1.0, 1.0, -1.0, -1.0])
    centre_angle = jnp.arctan2(y, x)
    rel = jnp.arctan2(cy, cx) - centre_angle[..., None]
    rel = jnp.mod(rel + jnp.pi, 2 * jnp.pi) - jnp.pi
    lo = centre_angle + rel.min(-1)
    hi = centre_angle + rel.max(-1)
    holds_sensor = (jnp.abs(x) <= half) & (jnp.abs(y) <= half)

    width = 2 * jnp.pi / grid.n_beams
    first = jnp.floor((lo + jnp.pi) / width).astype(jnp.int32)
    last = jnp.floor((hi + jnp.pi) / width).astype(jnp.int32)
    count = jnp.clip(last - first + 1, 1, grid.n_beams)
    level = jnp.floor(jnp.log2(count.astype(jnp.float32))).astype(jnp.int32)
    level = jnp.clip(level, 0, n_levels(grid.n_beams) - 1)
    first_beam = jnp.mod(first, grid.n_beams)
    last_query = jnp.mod(first + count - (1 << level), grid.n_beams)

    dx = jnp.maximum(jnp.abs(x) - half, 0.0)
    dy = jnp.maximum(jnp.abs(y) - half, 0.0)
    r_near = jnp.sqrt(dx * dx + dy * dy)
    r_far = jnp.sqrt((jnp.abs(x) + half) ** 2 + (jnp.abs(y) + half) ** 2)
    return CellGeometry(
        x=x,
        y=y,
        r_centre=jnp.sqrt(x * x + y * y),
        r_near=r_near,
        r_far=r_far,
        first_beam=first_beam,
        last_query=last_query,
        level=level,
        holds_sensor=holds_sensor,
    )


def cast(dirs, circle_centres, circle_radii, circle_on, boxes, box_on):
    """Nearest hit (B,) along each beam over all active obstacles; inf if none.

    Obstacles are in the sensor frame: circles (n, 2) and (n,), boxes (m, 5); `*_on` are bool masks.
    """
    dist = jnp.full(dirs.shape[:1], jnp.inf)
    if circle_radii.shape[0]:
        d = jax.vmap(geometry.ray_circle_distance, in_axes=(None, 0, 0))(
            dirs, circle_centres, circle_radii
        )
        dist = jnp.minimum(dist, jnp.where(circle_on[:, None], d, jnp.inf).min(0))
    if boxes.shape[0]:
        d = jax.vmap(geometry.ray_box_distance, in_axes=(None, 0))(dirs, boxes)
        dist = jnp.minimum(dist, jnp.where(box_on[:, None], d, jnp.inf).min(0))
    return dist


def sector_min_table(beam_dist):
    """Sparse table (levels, B): entry [k, b] is the min over beams b .. b + 2^k - 1 (cyclic)."""
    n = beam_dist.shape[0]
    rows = [beam_dist]
    for k in range(1, n_levels(n)):
        prev = rows[-1]
        rows.append(jnp.minimum(prev, jnp.roll(prev, -(1 << (k - 1)))))
    return jnp.stack(rows)


def classify(beam_dist, cells: CellGeometry, grid: GridParams):
    """OGM (size, size) of FREE / OCCUPIED / UNKNOWN from the beam hit distances (B,)."""
    table = sector_min_table(beam_dist).reshape(-1)
    n = beam_dist.shape[0]
    nearest = jnp.minimum(
        table[cells.level * n + cells.first_beam], table[cells.level * n + cells.last_query]
    )
    occluded = nearest < cells.r_near
    occupied = (nearest >= cells.r_near) & (nearest <= cells.r_far)
    value = jnp.where(occupied, OCCUPIED, FREE)
    value = jnp.where(occluded, UNKNOWN, value)
    value = jnp.where(cells.holds_sensor, FREE, value)
    return jnp.where(cells.r_centre > grid.max_range, UNKNOWN, value)
