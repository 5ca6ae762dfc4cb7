"""The observation model: the ego's LIDAR OGM, the road raster and the speed plane, in the ego frame.

The observation is (size, size, 4) float32: the OGM now, the OGM at the previous step, the road
raster and the speed plane v / speed_scale. In the smooth mode (temperature > 0) the OGM and road
raster are their soft relaxations (`jaxocc.sim.smooth`).
"""
from __future__ import annotations

from typing import Tuple

import jax.numpy as jnp

from jaxocc.sim import fusion, ogm, road, smooth
from jaxocc.sim.state import EnvParams, EnvState, ego_box, obstacles


def sensed_obstacles(state: EnvState, params: EnvParams) -> ogm.Obstacles:
    """The obstacles at state.t in the LIDAR (ego) frame."""
    box = ego_box(state.ego, params)
    t = state.t.astype(jnp.float32) * params.dynamics.step_seconds
    return obstacles(state, t, params).in_frame(box[0], box[1], box[2])


def _soft_ogm(obstacles_seen: ogm.Obstacles, params: EnvParams):
    """P(occupied) + 0.5 P(not occupied, unknown) per cell (size, size)."""
    cells = ogm.cell_geometry(params.grid)
    x, y = jnp.asarray(cells.x), jnp.asarray(cells.y)
    temp = params.temperature
    out_of_range = (cells.r_centre > params.grid.max_range).astype(jnp.float32)
    unknown = smooth.soft_or(jnp.stack([smooth.hidden_probability(x, y, obstacles_seen, temp), out_of_range]))
    occupied = smooth.occupancy_probability(x, y, obstacles_seen, params.grid.resolution, temp)
    return occupied * ogm.OCCUPIED + (1.0 - occupied) * unknown * ogm.UNKNOWN


def perceive(state: EnvState, params: EnvParams) -> jnp.ndarray:
    """The OGM (size, size) seen from the ego at state.t (soft in the smooth mode)."""
    seen = sensed_obstacles(state, params)
    return smooth.hard_or_soft(params, ogm.occupancy_grid(seen, params.grid), lambda: _soft_ogm(seen, params))


def scan(state: EnvState, params: EnvParams) -> jnp.ndarray:
    """A LIDAR scan (n_beams,) from the ego at state.t: hit distances (m), inf where none."""
    return ogm.scan(sensed_obstacles(state, params), params.grid.n_beams, params.grid.max_range)


def road_channel(state: EnvState, params: EnvParams) -> jnp.ndarray:
    """Road raster (size, size) in the ego frame (soft in the smooth mode)."""
    cells = ogm.cell_geometry(params.grid)
    box = ego_box(state.ego, params)
    (pose,) = fusion.materialise(jnp.stack([box[0], box[1], jnp.cos(box[2]), jnp.sin(box[2])]))
    x = pose[0] + pose[2] * cells.x - pose[3] * cells.y
    y = pose[1] + pose[3] * cells.x + pose[2] * cells.y
    return smooth.hard_or_soft(params, road.road_raster(x, y, params.layout),
                               lambda: smooth.road_raster(x, y, params.layout, params.temperature))


def observe(state: EnvState, params: EnvParams, first=False) -> Tuple[jnp.ndarray, EnvState]:
    """Perceive from `state`: (obs (size, size, 4), state with its `ogm` updated).

    The previous-OGM channel is state.ogm, or the new OGM itself where `first` (bool, a new
    episode) is true.
    """
    grid_now = perceive(state, params)
    grid_prev = jnp.where(first, grid_now, state.ogm)
    speed = jnp.full_like(grid_now, state.ego.v / params.speed_scale)
    obs = jnp.stack([grid_now, grid_prev, road_channel(state, params), speed], axis=-1)
    return obs, state.replace(ogm=grid_now)
