"""The occlusion environment, gymnax style: pure `reset` and `step` over dataclass state and params.

    env = jaxocc.make("pedestrian_crossing")
    params = env.default_params                      # or env.make_params(difficulty=3, ...)
    obs, state = env.reset(key, params)
    obs, state, reward, done, info = env.step(key, state, action, params)

Everything is jittable and vmappable; batch with `jax.vmap` (see `jaxocc.wrappers.AutoReset`).
The observation is (size, size, 4) float32 in the ego frame: OGM now, OGM at the previous step,
road raster, and the speed plane v / speed_scale.
"""
from __future__ import annotations

import os
from typing import Any, Dict, Tuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxocc import actors, dynamics, fusion, geometry, ogm, reward, road, smooth
from jaxocc.dynamics import DynamicsParams, EgoState
from jaxocc.ogm import GridParams
from jaxocc.scenes import N_DIFFICULTIES, SceneLayout, get_layout


@struct.dataclass
class EnvParams:
    """Everything that configures an episode. Float fields may be traced (no recompile)."""

    layout: SceneLayout
    grid: GridParams = GridParams()
    dynamics: DynamicsParams = DynamicsParams()
    difficulty: Any = 1  # 1..5; a traced value outside the range is clipped
    max_steps: Any = 30  # time limit (steps); reaching it truncates the episode
    speed_scale: float = 20.0  # speed channel = v / speed_scale
    # The smooth mode (jaxocc.smooth): collisions, visibility and occupancy relaxed with this
    # temperature (m); the step carries a collision probability instead of ending the episode.
    smooth: bool = struct.field(pytree_node=False, default=False)
    temperature: Any = 0.0

    def validate(self) -> "EnvParams":
        """Raise ValueError on a bad concrete value; return self. Traced values are not checked."""
        self.grid.validate()
        d = self.difficulty
        if not isinstance(d, jax.core.Tracer):
            d_arr = np.asarray(d)
            if d_arr.shape != () or d_arr != np.round(d_arr) or not 1 <= int(d_arr) <= N_DIFFICULTIES:
                raise ValueError(f"difficulty must be an int in 1..{N_DIFFICULTIES}, got {d!r}")
        m = self.max_steps
        if not isinstance(m, jax.core.Tracer) and not int(m) > 0:
            raise ValueError(f"max_steps must be > 0, got {m!r}")
        if self.layout.has_crosswalk and self.layout.curved:
            raise ValueError("a crosswalk is only supported on a straight road")
        temp = self.temperature
        if not isinstance(temp, jax.core.Tracer):
            if not float(np.min(temp)) >= 0:
                raise ValueError(f"temperature must be >= 0 (m; 0 is the hard simulator), got {temp!r}")
            if not self.smooth and float(np.max(temp)) != 0:
                raise ValueError("a temperature only applies in the smooth mode: pass smooth=True")
        dyn = self.dynamics
        if dyn.n_substeps <= 0:
            raise ValueError(f"n_substeps must be > 0, got {dyn.n_substeps!r}")
        return self


@struct.dataclass
class EnvState:
    """One episode's state. Obstacles are fixed at reset (a curriculum change applies next episode)."""

    ego: EgoState
    accel: jnp.ndarray  # mean acceleration of the last step (m/s^2)
    t: jnp.ndarray  # int32, steps elapsed
    difficulty: jnp.ndarray  # int32, difficulty the episode was built at
    peds: actors.Pedestrians
    boxes: jnp.ndarray  # (m, 5) static boxes: occluder and/or stopped vehicle
    box_on: jnp.ndarray  # (m,) bool
    barrier_centre: jnp.ndarray  # (2,)
    barrier_radius: jnp.ndarray  # () m; the barrier is absent when has_barrier is False
    ogm: jnp.ndarray  # (size, size) the OGM observed at time t


def _check_finite_callback(bad):
    if np.any(bad):
        raise FloatingPointError(
            "jaxocc: the action contains NaN or inf. Actions must be finite (v_f m/s, l_f m); "
            "check the policy's output."
        )


class Env:
    """One scene's environment. Build it with `jaxocc.make(scene)`."""

    def __init__(self, layout: SceneLayout, checked: bool = False):
        self.layout = layout
        self.checked = checked

    @property
    def name(self) -> str:
        return self.layout.name

    # ------------------------------------------------------------------ params
    @property
    def default_params(self) -> EnvParams:
        return self.make_params()

    def make_params(self, difficulty=1, grid: GridParams | None = None, **fields) -> EnvParams:
        """EnvParams for this scene, validated. `fields` override EnvParams fields by name."""
        v_lim = self.layout.speed_limit
        dyn = fields.pop("dynamics", DynamicsParams(v_f_range=(-6.0, v_lim + 5.0)))
        if "temperature" in fields and "smooth" not in fields and not isinstance(fields["temperature"], jax.core.Tracer):
            fields["smooth"] = float(np.max(fields["temperature"])) > 0
        params = EnvParams(
            layout=fields.pop("layout", self.layout),
            grid=grid if grid is not None else GridParams(),
            dynamics=dyn,
            difficulty=difficulty,
            **fields,
        )
        return params.validate()

    # ------------------------------------------------------------------ API
    def reset(self, key, params: EnvParams) -> Tuple[jnp.ndarray, EnvState]:
        """A new episode: (obs (size, size, 4), state)."""
        params = self.check_params(params)
        return self.observe(self.initial_state(key, params), params, first=True)

    def initial_state(self, key, params: EnvParams) -> EnvState:
        """A new episode's state, before anything is observed (its `ogm` is not yet set)."""
        lay = params.layout
        difficulty = jnp.clip(jnp.asarray(params.difficulty, jnp.int32), 1, N_DIFFICULTIES)
        k_v, k_ped, k_veh = jax.random.split(key, 3)
        lo, hi = lay.ego_speed0_range
        v0 = lo + (hi - lo) * jax.random.uniform(k_v)
        zero = jnp.zeros((), jnp.float32)
        ego = EgoState(s=zero, l=zero, v=v0, heading=zero)

        boxes, box_on = [], []
        if lay.has_occluder:
            boxes.append(actors.occluder_box(lay, difficulty))
            box_on.append(jnp.array(True))
        if lay.has_stopped_vehicle:
            box, present = actors.sample_stopped_vehicle(k_veh, lay)
            boxes.append(box)
            box_on.append(present)
        if lay.has_barrier:
            centre, radius = actors.barrier_circle(lay, difficulty)
        else:
            centre, radius = jnp.zeros(2), zero
        state = EnvState(
            ego=ego,
            accel=zero,
            t=jnp.zeros((), jnp.int32),
            difficulty=difficulty,
            peds=actors.sample_pedestrians(k_ped, lay, difficulty),
            boxes=jnp.stack(boxes) if boxes else jnp.zeros((0, 5)),
            box_on=jnp.stack(box_on) if box_on else jnp.zeros((0,), bool),
            barrier_centre=centre,
            barrier_radius=jnp.asarray(radius, jnp.float32),
            ogm=jnp.zeros((params.grid.size, params.grid.size)),
        )
        return state

    def observe(self, state: EnvState, params: EnvParams, first=False) -> Tuple[jnp.ndarray, EnvState]:
        """Perceive from `state`: (obs, state with its `ogm` updated).

        The previous-OGM channel is state.ogm, or the new OGM itself where `first` (bool, a new
        episode) is true.
        """
        grid_now = self.perceive(state, params)
        grid_prev = jnp.where(first, grid_now, state.ogm)
        speed = jnp.full_like(grid_now, state.ego.v / params.speed_scale)
        obs = jnp.stack([grid_now, grid_prev, self.road_channel(state, params), speed], axis=-1)
        return obs, state.replace(ogm=grid_now)

    def step(
        self, key, state: EnvState, action, params: EnvParams
    ) -> Tuple[jnp.ndarray, EnvState, jnp.ndarray, jnp.ndarray, Dict[str, jnp.ndarray]]:
        """Advance one step (step_seconds) under action (v_f m/s, l_f m).

        The action is clipped into v_f_range x l_f_range. A non-finite action raises in checked
        mode; otherwise it is replaced by "hold speed and offset" and info["invalid_action"] is set.
        `key` is unused (the scene is random only at reset) and kept for the gymnax signature.
        """
        params = self.check_params(params)
        state, reward, done, info = self.transition(key, state, action, params)
        obs, state = self.observe(state, params)
        return obs, state, reward, done, info

    def transition(self, key, state: EnvState, action, params: EnvParams):
        """The dynamics of `step` without the observation: (state, reward, done, info).

        The returned state's `ogm` is still the previous step's. `key` is unused (the scene is
        random only at reset).
        """
        del key
        dyn, lay = params.dynamics, params.layout
        action = jnp.asarray(action, jnp.float32)
        invalid = ~jnp.all(jnp.isfinite(action))
        if self.checked:
            jax.debug.callback(_check_finite_callback, invalid)
        hold = jnp.stack([state.ego.v, state.ego.l])
        action = jnp.where(invalid, hold, dynamics.clip_action(jnp.nan_to_num(action), dyn))

        h = dyn.step_seconds / dyn.n_substeps
        t_start = state.t.astype(jnp.float32) * dyn.step_seconds

        def body(carry, k):
            ego, survival = carry
            new = dynamics.substep(ego, action, dyn)
            p = self.collision_probability(state, new, t_start + (k + 1) * h, params)
            # Freeze the ego once it has surely collided (the hard mode's first colliding sub-step).
            ego = jax.tree.map(lambda a, b: jnp.where(survival <= 0.0, a, b), ego, new)
            return (ego, survival * (1.0 - p)), None

        (ego, survival), _ = jax.lax.scan(
            body, (state.ego, jnp.ones((), jnp.float32)), jnp.arange(dyn.n_substeps)
        )
        p_collision = 1.0 - survival
        collision = survival <= 0.0
        accel = (ego.v - state.ego.v) / dyn.step_seconds
        success = (ego.s >= lay.road_length) & ~collision
        terminated = collision | success
        t = state.t + 1
        truncated = (t >= params.max_steps) & ~terminated
        # The expected reward: 0 on collision, so the hard mode's reward where p is 0 or 1.
        r = survival * reward.reward(ego.v, accel, ego.l, False, lay.speed_limit)
        info = {
            "speed": ego.v,
            "accel": accel,
            "lateral_offset": ego.l,
            "progress": ego.s,
            "collision": collision,
            "collision_prob": p_collision,  # 0 or 1 but in the smooth mode
            "success": success,
            "terminated": terminated,
            "truncated": truncated,
            "difficulty": state.difficulty,
            "invalid_action": invalid,
        }
        return state.replace(ego=ego, accel=accel, t=t), r, terminated | truncated, info

    # ------------------------------------------------------------------ pieces
    def ego_box(self, ego: EgoState, params: EnvParams) -> jnp.ndarray:
        """World box (5,) of the ego footprint."""
        lay = params.layout
        x, y, yaw = road.frenet_to_world(ego.s, ego.l, lay)
        return jnp.stack([x, y, yaw + ego.heading, 0.5 * lay.ego_length, 0.5 * lay.ego_width])

    def obstacles(self, state: EnvState, t, params: EnvParams) -> ogm.Obstacles:
        """The obstacles at time t (s), world frame."""
        lay = params.layout
        centres, on = actors.pedestrian_positions(state.peds, t)
        k = 1 if lay.has_barrier else 0
        return ogm.Obstacles(
            ped_centres=centres,
            ped_radius=jnp.asarray(lay.ped_radius, jnp.float32),
            ped_on=on,
            boxes=state.boxes,
            box_on=state.box_on,
            barrier_centres=state.barrier_centre[None][:k],
            barrier_radii=state.barrier_radius[None][:k],
        )

    def collides(self, state: EnvState, ego: EgoState, t, params: EnvParams):
        """Whether the ego footprint at `ego` touches any obstacle at time t (s)."""
        box = self.ego_box(ego, params)
        obs = self.obstacles(state, t, params)
        hit = jnp.any(obs.ped_on & geometry.box_circle_overlap(box, obs.ped_centres, obs.ped_radius))
        hit = hit | jnp.any(geometry.box_circle_overlap(box, obs.barrier_centres, obs.barrier_radii))
        if obs.boxes.shape[0]:
            overlap = jax.vmap(geometry.box_box_overlap, in_axes=(None, 0))(box, obs.boxes)
            hit = hit | jnp.any(obs.box_on & overlap)
        return hit

    def collision_probability(self, state: EnvState, ego: EgoState, t, params: EnvParams):
        """P(collision) of the ego at `ego` at time t: 0 or 1 (`collides`), or in the smooth mode
        with temperature > 0, the soft overlap (`jaxocc.smooth`)."""
        hard = self.collides(state, ego, t, params).astype(jnp.float32)
        if not params.smooth:
            return hard
        soft = smooth.collision_probability(self.ego_box(ego, params), self.obstacles(state, t, params),
                                            params.temperature)
        return jnp.where(params.temperature > 0, soft, hard)

    def sensed_obstacles(self, state: EnvState, params: EnvParams) -> ogm.Obstacles:
        """The obstacles at state.t in the LIDAR (ego) frame."""
        box = self.ego_box(state.ego, params)
        t = state.t.astype(jnp.float32) * params.dynamics.step_seconds
        return self.obstacles(state, t, params).in_frame(box[0], box[1], box[2])

    def perceive(self, state: EnvState, params: EnvParams) -> jnp.ndarray:
        """The OGM (size, size) seen from the ego at state.t; in the smooth mode with temperature
        > 0, P(occupied) + 0.5 P(free-not, unknown) per cell (`jaxocc.smooth`)."""
        obstacles = self.sensed_obstacles(state, params)
        hard = ogm.occupancy_grid(obstacles, params.grid)
        if not params.smooth:
            return hard
        cells = ogm.cell_geometry(params.grid)
        x, y = jnp.asarray(cells.x), jnp.asarray(cells.y)
        temp = params.temperature
        out_of_range = (cells.r_centre > params.grid.max_range).astype(jnp.float32)
        unknown = smooth.soft_or(jnp.stack([smooth.hidden_probability(x, y, obstacles, temp), out_of_range]))
        occupied = smooth.occupancy_probability(x, y, obstacles, params.grid.resolution, temp)
        soft = occupied * ogm.OCCUPIED + (1.0 - occupied) * unknown * ogm.UNKNOWN
        return jnp.where(temp > 0, soft, hard)

    def scan(self, state: EnvState, params: EnvParams) -> jnp.ndarray:
        """A LIDAR scan (n_beams,) from the ego at state.t: hit distances, inf where none."""
        return ogm.scan(self.sensed_obstacles(state, params), params.grid.n_beams, params.grid.max_range)

    def road_channel(self, state: EnvState, params: EnvParams) -> jnp.ndarray:
        """Road raster (size, size) in the ego frame (soft in the smooth mode, `jaxocc.smooth`)."""
        cells = ogm.cell_geometry(params.grid)
        box = self.ego_box(state.ego, params)
        (pose,) = fusion.materialise(jnp.stack([box[0], box[1], jnp.cos(box[2]), jnp.sin(box[2])]))
        x = pose[0] + pose[2] * cells.x - pose[3] * cells.y
        y = pose[1] + pose[3] * cells.x + pose[2] * cells.y
        hard = road.road_raster(x, y, params.layout)
        if not params.smooth:
            return hard
        return jnp.where(params.temperature > 0, smooth.road_raster(x, y, params.layout, params.temperature), hard)

    def check_params(self, params: EnvParams) -> EnvParams:
        """`params`, validated and checked to be EnvParams of this scene (else a clear error)."""
        if not isinstance(params, EnvParams):
            raise TypeError(f"params must be EnvParams, got {type(params).__name__}")
        if params.layout.name != self.layout.name:
            raise ValueError(
                f"params are for scene {params.layout.name!r} but this env is {self.layout.name!r}"
            )
        return params.validate()

    def observation_shape(self, params: EnvParams) -> Tuple[int, int, int]:
        return (params.grid.size, params.grid.size, 4)

    def action_bounds(self, params: EnvParams) -> Tuple[Tuple[float, float], Tuple[float, float]]:
        """((v_f min, l_f min), (v_f max, l_f max)): the box actions are clipped into."""
        dyn = params.dynamics
        return (dyn.v_f_range[0], dyn.l_f_range[0]), (dyn.v_f_range[1], dyn.l_f_range[1])


def make(scene: str, checked: bool | None = None) -> Env:
    """The environment of scene `scene` ("pedestrian_crossing" or "curved_road").

    checked=True (or the environment variable JAXOCC_CHECKED=1) raises on a non-finite action,
    inside jit and vmap too, instead of replacing it.
    """
    if checked is None:
        checked = os.environ.get("JAXOCC_CHECKED", "0") not in ("", "0")
    return Env(get_layout(scene), checked=checked)
