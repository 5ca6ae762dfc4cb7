"""The paper's three rule-based planners, as jittable policies `act(obs) -> (v_f, l_f)`.

They read only what an agent reads — the OGM (channel 0), the road raster (channel 2) and the
speed plane (channel 3) of the (size, size, 4) observation — plus constants known in advance (the
grid geometry, the speed limit, the lane width, the ego's size and the dynamics' time constant).
They never see actor positions, so they run unchanged in the SUMO harness.

- fixed: the speed limit, whatever it sees.
- naive: ignores occlusion. If an occupied cell lies in its path it slows at a constant
  deceleration of at most `decel` (4 m/s^2) so as to stop `margin` before it; it cannot brake
  harder, so it can still collide.
- aware: assumes an object at the nearest unknown cell on or beside its path (within `beside` m
  of it, on road, crosswalk or sidewalk) and keeps a speed from which it can stop at `decel`
  before that point (braking up to the ego's limit when it must), and shifts laterally within its
  lane away from the occluded side to see around it.

The path is the ego's lane as the road raster shows it: per grid row, the lane centre lies half a
lane inside the right-most road cell (the ego drives in the right-most lane in both scenes), and
the path is the cells within `half_width` of it, ahead of the ego's front. Distances are straight
lines from the ego's front.
"""
from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
from flax import struct

from jaxocc import ogm, road

PLANNERS = ("fixed", "naive", "aware")


@struct.dataclass
class PlannerParams:
    """Planner constants (floats may be traced: jaxocc's ablations differentiate through them)."""

    speed_limit: float  # m/s
    speed_scale: float = 20.0  # the env's speed plane = v / speed_scale
    lane_width: float = 3.5  # m
    front: float = 2.25  # m, ego centre to front bumper
    half_width: float = 1.5  # m, half the path's width (ego half width 0.9 m + 0.6 m)
    decel: float = 4.0  # m/s^2, the planned deceleration
    margin: float = 1.5  # m, stop this far before the point
    beside: float = 2.0  # m, aware: unknown cells this close to the path count
    shift: float = 0.8  # m, aware: lateral offset away from the occlusion
    creep: float = 0.5  # m/s, aware: a target speed below this is a stop
    tau_v: float = 1.0  # s, the dynamics' speed time constant
    step_seconds: float = 1.0


def planner_params(env, env_params) -> PlannerParams:
    """PlannerParams from an env's layout and dynamics (constants an agent designer knows)."""
    lay, dyn = env_params.layout, env_params.dynamics
    return PlannerParams(speed_limit=lay.speed_limit, speed_scale=env_params.speed_scale,
                         lane_width=lay.lane_width, front=0.5 * lay.ego_length,
                         tau_v=dyn.tau_v, step_seconds=dyn.step_seconds)


def lane_geometry(obs, grid: ogm.GridParams, p: PlannerParams):
    """(distance (size, size) from the ego's front, lateral offset from the lane centre, has_lane
    (size, 1): rows where the raster shows road)."""
    cells = ogm.cell_geometry(grid)
    raster = obs[..., 2]
    on_road = raster >= 0.5 * (road.CROSSWALK + road.SIDEWALK)  # road or crosswalk
    y = jnp.asarray(cells.y)
    right_edge = jnp.min(jnp.where(on_road, y, jnp.inf), axis=-1, keepdims=True) - 0.5 * grid.resolution
    has_lane = jnp.isfinite(right_edge)
    centre = jnp.where(has_lane, right_edge + 0.5 * p.lane_width, 0.0)
    dist = jnp.hypot(jnp.asarray(cells.x), y) - p.front
    ahead = jnp.asarray(cells.x) > p.front
    dist = jnp.where(ahead, dist, jnp.inf)
    return dist, y - centre, has_lane


def stopping_speed(distance, decel, reaction=0.0):
    """The speed v (m/s) from which `reaction` s at v, then a constant deceleration `decel`,
    stop within `distance` (m): v * reaction + v^2 / (2 decel) = distance."""
    d = jnp.maximum(distance, 0.0)
    return decel * (jnp.sqrt(reaction ** 2 + 2.0 * d / decel) - reaction)


def speed_command(v0, v_next, p: PlannerParams):
    """The v_f whose first-order trajectory from v0 reaches v_next after one step."""
    decay = jnp.exp(-p.step_seconds / p.tau_v)
    return (v_next - v0 * decay) / (1.0 - decay)


def _nearest(mask, dist):
    return jnp.min(jnp.where(mask, dist, jnp.inf))


def fixed(obs, grid: ogm.GridParams, p: PlannerParams):
    """(v_lim, 0) for every observation (..., size, size, 4)."""
    v = jnp.full(obs.shape[:-3], p.speed_limit)
    return jnp.stack([v, jnp.zeros_like(v)], axis=-1)


def _single(kind: str, obs, grid: ogm.GridParams, p: PlannerParams):
    v0 = obs[0, 0, 3] * p.speed_scale
    raster = obs[..., 2]
    dist, lateral, has_lane = lane_geometry(obs, grid, p)
    in_path = has_lane & (jnp.abs(lateral) <= p.half_width + 0.5 * grid.resolution)  # cells touching it
    occupied = obs[..., 0] >= 0.5 * (ogm.OCCUPIED + ogm.UNKNOWN)
    carriageway = raster >= 0.5 * (road.CROSSWALK + road.SIDEWALK)  # road or crosswalk
    # An object may sit anywhere in its cell: measure to the cell's nearest point.
    d_obj = _nearest(in_path & occupied & carriageway, dist) - p.margin - grid.resolution / jnp.sqrt(2.0)
    target = jnp.minimum(p.speed_limit, stopping_speed(d_obj, p.decel))
    if kind == "naive":
        v_next = jnp.maximum(target, v0 - p.decel * p.step_seconds)
        return jnp.stack([speed_command(v0, v_next, p), jnp.float32(0.0)])
    near = has_lane & (jnp.abs(lateral) <= p.half_width + p.beside)
    # Pedestrians on the crosswalk beside the path will walk into it: yield to them too.
    on_crosswalk = jnp.abs(raster - road.CROSSWALK) < 0.1
    d_user = _nearest(near & occupied & on_crosswalk, dist) - p.margin - grid.resolution / jnp.sqrt(2.0)
    unknown = jnp.abs(obs[..., 0] - ogm.UNKNOWN) < 0.25
    where_users = raster >= 0.5 * (road.OFFROAD + road.SIDEWALK)  # sidewalk, crosswalk, road
    hidden = near & unknown & where_users
    d_hidden = _nearest(hidden, dist) - p.margin
    # Never wait on a crosswalk: with a threat at or near it, stop before it instead.
    crosswalk = in_path & on_crosswalk
    d_cw = _nearest(crosswalk, dist)
    d_cw_far = jnp.max(jnp.where(crosswalk, dist, -jnp.inf))
    d_threat = jnp.minimum(d_user, d_hidden)
    before_cw = jnp.isfinite(d_cw) & (d_cw > 0.5 * grid.resolution) & (d_threat < d_cw_far + p.margin)
    d_stop = jnp.where(before_cw, jnp.minimum(d_threat, d_cw - p.margin), d_threat)
    target = jnp.minimum(target, stopping_speed(d_stop, p.decel, p.step_seconds))
    # Look around the occlusion: shift away from the side of the nearest hidden cell.
    nearest_side = jnp.sign(jnp.sum(jnp.where(hidden & (dist <= jnp.min(jnp.where(hidden, dist, jnp.inf))),
                                              lateral, 0.0)))
    l_f = jnp.where(jnp.isfinite(d_hidden), -p.shift * nearest_side, 0.0)
    target = jnp.where(target < p.creep, 0.0, target)  # stop rather than creep into a point
    return jnp.stack([speed_command(v0, target, p), l_f])


def make(name: str, grid: ogm.GridParams, params: PlannerParams) -> Callable:
    """The planner `name` as act(obs) -> action, for obs (..., size, size, 4); jittable."""
    if name not in PLANNERS:
        raise ValueError(f"unknown planner {name!r}; valid planners: {', '.join(PLANNERS)}")
    if name == "fixed":
        return lambda obs: fixed(obs, grid, params)

    def act(obs):
        batch = obs.reshape((-1,) + obs.shape[-3:])
        actions = jax.vmap(lambda o: _single(name, o, grid, params))(batch)
        return actions.reshape(obs.shape[:-3] + (2,))

    return act


def for_env(name: str, env, env_params) -> Callable:
    """The planner `name` for an env's grid and layout."""
    return make(name, env_params.grid, planner_params(env, env_params))

