"""The paper's three rule-based planners, as jittable policies `act(obs) -> (v_f, l_f)`.

They read only what an agent reads — the OGM (channel 0), the road raster (channel 2) and the
speed plane (channel 3) of the (size, size, 4) observation — plus constants known in advance (the
grid geometry, the speed limit, the lane width and count, the ego's size and the dynamics' time
constant). They never see actor positions, so they run unchanged in the SUMO harness.

- fixed: the speed limit, whatever it sees.
- naive: ignores occlusion. If an occupied carriageway cell lies in its lane it slows at a
  constant deceleration of at most `decel` (4 m/s^2) so as to stop `margin` before it; it
  cannot brake harder, so it can still collide.
- aware: assumes an object at the nearest unknown cell on or beside its path (within `beside` m
  of the lane, where road users may be: road, crosswalk, sidewalk) and keeps a speed from which
  it can stop at `decel` before that point, counting the distance it covers before its next
  decision (one step); it also yields to pedestrians on the crosswalk beside its lane, never
  waits on a crosswalk (with a threat near it, it stops before it), and shifts within its lane
  away from the occluded side to see around it.

The lane comes from the road raster, per grid row: the carriageway spans [right edge, left edge]
and holds `lanes` lanes, the ego's the right-most; offsets are rescaled where the road crosses a
row at an angle (the curve). An occupied cell counts as in the lane when its centre lies half a
cell inside it: a wall or a parked van beside the lane shares cells with the lane's edge.
Distances are straight lines from the ego's front to cell centres (to the cell's nearest point
for objects).
"""
from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
from flax import struct

from jaxocc.sim import ogm, road

PLANNERS = ("fixed", "naive", "aware")


@struct.dataclass
class PlannerParams:
    """Planner constants (floats may be traced: jaxocc's ablations differentiate through them)."""

    speed_limit: float  # m/s
    speed_scale: float = 20.0  # the env's speed plane = v / speed_scale
    lane_width: float = 3.5  # m
    lanes: int = struct.field(pytree_node=False, default=1)  # lanes of the carriageway; the ego's is the right-most
    front: float = 2.25  # m, ego centre to front bumper
    half_width: float = 1.5  # m, half the path's width (ego half width 0.9 m + 0.6 m)
    decel: float = 4.0  # m/s^2, the planned deceleration
    margin: float = 2.5  # m, stop this far before the point
    beside: float = 2.5  # m, aware: unknown cells this close to the path count
    shift: float = 0.8  # m, aware: lateral offset away from the occlusion
    creep: float = 0.5  # m/s, aware: a target speed below this is a stop
    tau_v: float = 1.0  # s, the dynamics' speed time constant
    step_seconds: float = 1.0


def planner_params(env, env_params) -> PlannerParams:
    """PlannerParams from an env's layout and dynamics (constants an agent designer knows)."""
    lay, dyn = env_params.layout, env_params.dynamics
    return PlannerParams(speed_limit=lay.road.speed_limit, speed_scale=env_params.speed_scale,
                         lane_width=lay.road.lane_width, lanes=1 + lay.road.lanes_left, front=0.5 * lay.ego.length,
                         tau_v=dyn.tau_v, step_seconds=dyn.step_seconds)


def lane_geometry(obs, grid: ogm.GridParams, p: PlannerParams):
    """(distance (size, size) from the ego's front, lateral offset (m) from the lane centre,
    has_lane (size, 1): rows where the raster shows road).

    Per grid row the carriageway spans [right edge, left edge]; it holds `lanes` lanes, and the
    ego's is the right-most, so its centre is half a row-lane inside the right edge. Where the
    road crosses a row at an angle (the curve) the row's cross-section is wider than the road;
    offsets are rescaled to metres across the lane."""
    cells = ogm.cell_geometry(grid)
    on_road = obs[..., 2] >= 0.5 * (road.CROSSWALK + road.SIDEWALK)  # road or crosswalk
    y = jnp.asarray(cells.y)
    half_cell = 0.5 * grid.resolution
    right = jnp.min(jnp.where(on_road, y, jnp.inf), axis=-1, keepdims=True) - half_cell
    left = jnp.max(jnp.where(on_road, y, -jnp.inf), axis=-1, keepdims=True) + half_cell
    has_lane = jnp.isfinite(right)
    row_lane = jnp.where(has_lane, (left - right) / p.lanes, p.lane_width)
    centre = jnp.where(has_lane, right + 0.5 * row_lane, 0.0)
    lateral = (y - centre) * (p.lane_width / jnp.maximum(row_lane, p.lane_width))
    dist = jnp.hypot(jnp.asarray(cells.x), y) - p.front
    dist = jnp.where(jnp.asarray(cells.x) > p.front, dist, jnp.inf)
    return dist, lateral, has_lane


def next_speed_to_stop(distance, v0, decel, step):
    """The highest speed v at the end of this step (from v0, speed changing linearly over `step`
    s) from which `decel` still stops within `distance` (m) of where the step began:
    (v0 + v) / 2 * step + v^2 / (2 decel) = distance."""
    room = distance - 0.5 * v0 * step
    v = decel * (jnp.sqrt(0.25 * step * step + 2.0 * jnp.maximum(room, 0.0) / decel) - 0.5 * step)
    return jnp.where(room > 0, v, 0.0)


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
    occupied = obs[..., 0] >= 0.5 * (ogm.OCCUPIED + ogm.UNKNOWN)
    unknown = jnp.abs(obs[..., 0] - ogm.UNKNOWN) < 0.25
    carriageway = raster >= 0.5 * (road.CROSSWALK + road.SIDEWALK)  # road or crosswalk
    # Cells whose centre lies at least half a cell inside the lane: a wall or a parked van beside
    # the lane shares cells with its edge and must not count.
    in_path = has_lane & (jnp.abs(lateral) <= 0.5 * (p.lane_width - grid.resolution))
    # Objects in the lane, and pedestrians on the crosswalk beside it (they are crossing into it).
    # An object may sit anywhere in its cell: measure to the cell's nearest point.
    near = has_lane & (jnp.abs(lateral) <= p.half_width + p.beside)
    on_crosswalk = jnp.abs(raster - road.CROSSWALK) < 0.1
    objects = (in_path & occupied & carriageway) | (near & occupied & on_crosswalk)
    d_obj = _nearest(objects, dist) - p.margin - grid.resolution / jnp.sqrt(2.0)
    v_obj = next_speed_to_stop(d_obj, v0, p.decel, p.step_seconds)
    if kind == "naive":  # brakes at most at decel, and only for what it sees
        v_next = jnp.maximum(jnp.minimum(p.speed_limit, v_obj), v0 - p.decel * p.step_seconds)
        return jnp.stack([speed_command(v0, v_next, p), jnp.float32(0.0)])
    v_obj = jnp.where(v_obj < p.creep, 0.0, v_obj)  # stop: never creep into an object
    # The nearest unknown cell where a road user may be, on or beside the path.
    where_users = raster >= 0.5 * (road.OFFROAD + road.SIDEWALK)  # sidewalk, crosswalk, road
    hidden = near & unknown & where_users
    d_hidden = _nearest(hidden, dist) - p.margin
    # Never wait on a crosswalk: with a threat at or near it, stop before it instead.
    crosswalk = in_path & on_crosswalk
    d_cw = _nearest(crosswalk, dist)
    d_cw_far = jnp.max(jnp.where(crosswalk, dist, -jnp.inf))
    before_cw = (jnp.isfinite(d_cw) & (d_cw > 0.5 * grid.resolution)
                 & (jnp.minimum(d_obj, d_hidden) < d_cw_far + p.margin))
    d_stop = jnp.where(before_cw, jnp.minimum(d_hidden, d_cw - p.margin), d_hidden)
    v_hidden = next_speed_to_stop(d_stop, v0, p.decel, p.step_seconds)
    target = jnp.minimum(p.speed_limit, jnp.minimum(v_obj, v_hidden))
    # Look around the occlusion: shift away from the side of the nearest hidden cell beside the
    # path (not on it: the shadow of a car ahead is no side).
    beside = hidden & (jnp.abs(lateral) > p.half_width)
    nearest = beside & (dist <= jnp.min(jnp.where(beside, dist, jnp.inf)))
    side = jnp.sign(jnp.sum(jnp.where(nearest, lateral, 0.0)))
    l_f = -p.shift * side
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

