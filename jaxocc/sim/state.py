"""The driving env's params and state, and the world they describe at a time t.

`EnvParams` configures an episode (the layout, grid, dynamics, difficulty, time limit, smooth mode);
`EnvState` is one episode's state. `ego_box` and `obstacles` read the world out of them for the
observation (`jaxocc.sim.observation`) and the collision model (`jaxocc.sim.collision`).
"""
from __future__ import annotations

from typing import Any, Optional

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxocc.checks import POSITIVE, POSITIVE_INT, PROBABILITY, Range, check, check_interval
from jaxocc.sim import actors, ogm, road
from jaxocc.sim.dynamics import DynamicsParams, EgoState
from jaxocc.sim.ogm import GridParams
from jaxocc.sim.scenes import N_DIFFICULTIES, SceneLayout


def _concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def check_difficulty(d) -> None:
    """Raise ValueError unless `d` is an integer 1..N_DIFFICULTIES (an int, a numpy or JAX integer
    scalar, or an integral float); a bool, a string or None is refused. Traced values pass."""
    if not _concrete(d):
        return
    bad = ValueError(f"difficulty must be an int in 1..{N_DIFFICULTIES}, got {d!r}")
    if d is None or isinstance(d, (bool, np.bool_, str, bytes)):
        raise bad
    try:
        arr = np.asarray(d)
    except Exception:
        raise bad from None
    if arr.shape != () or not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise bad
    if arr != np.round(arr) or not 1 <= int(arr) <= N_DIFFICULTIES:
        raise bad


START_JITTER = Range(-2.0, 2.0)  # s: the range of ped_start_jitter's ends
# The training params' pedestrian variety, from SUMO's persons against the JAX walk (python -m
# benchmarks.pedestrians, 800 persons of 200 scenes): the 5th to 95th percentile of the time they
# enter the road against the JAX pedestrians (-0.13 to +0.61 s), and the share that crosses on a
# stripe nearer the centre line (280 of 800).
TRAINING_VARIETY = {"ped_start_jitter": (-0.13, 0.61), "ped_stripe_prob": 0.35}


@struct.dataclass
class EnvParams:
    """Everything that configures an episode. Float fields may be traced (no recompile)."""

    layout: SceneLayout
    grid: GridParams = GridParams()
    dynamics: DynamicsParams = DynamicsParams()
    difficulty: Any = 1  # 1..5; a traced value outside the range is clipped
    max_steps: Any = 30  # time limit (steps); reaching it truncates the episode
    speed_scale: float = 20.0  # speed channel = v / speed_scale
    # The smooth mode (jaxocc.sim.smooth): collisions, visibility and occupancy relaxed with this
    # temperature (m); the step carries a collision probability instead of ending the episode.
    smooth: bool = struct.field(pytree_node=False, default=False)
    temperature: Any = 0.0
    # The pedestrians' variety (`actors.vary_pedestrians`): domain randomisation against the JAX
    # walk, on in training (`TRAINING_VARIETY`, `Env.training_params`), off (these defaults) in
    # evaluation and in the paired SUMO replays.
    ped_start_jitter: Any = (0.0, 0.0)  # s: each pedestrian's t0 moved by U(low, high)
    ped_stripe_prob: Any = 0.0  # probability that a pedestrian crosses one stripe nearer the centre line

    def validate(self) -> "EnvParams":
        """Raise ValueError on a bad concrete value; return self. Traced values are not checked."""
        self.grid.validate()
        self.layout.validate()
        self.dynamics.validate()
        check_difficulty(self.difficulty)
        check("max_steps", self.max_steps, POSITIVE_INT)
        check("speed_scale", self.speed_scale, POSITIVE)
        check_interval("ped_start_jitter", self.ped_start_jitter, START_JITTER)
        check("ped_stripe_prob", self.ped_stripe_prob, PROBABILITY)
        temp = self.temperature
        if _concrete(temp):
            if not (np.all(np.isfinite(temp)) and float(np.min(temp)) >= 0):
                raise ValueError(f"temperature must be >= 0 and finite (m; 0 is the hard simulator), got {temp!r}")
            if not self.smooth and float(np.max(temp)) != 0:
                raise ValueError("a temperature only applies in the smooth mode: pass smooth=True")
        return self


@struct.dataclass
class EnvState:
    """One episode's state. Obstacles are fixed at reset (a curriculum change applies next episode)."""

    ego: EgoState
    accel: jnp.ndarray  # mean acceleration of the last step (m/s^2)
    t: jnp.ndarray  # int32, steps elapsed
    difficulty: jnp.ndarray  # int32, difficulty the episode was built at
    peds: actors.Pedestrians
    boxes: jnp.ndarray  # (m, 5) static boxes (the occluder)
    box_on: jnp.ndarray  # (m,) bool
    vehicle: Optional[actors.Vehicle]  # the jam car, None where the scene has none
    barrier_centre: jnp.ndarray  # (2,)
    barrier_radius: jnp.ndarray  # () m; unused where the layout has no barrier
    ogm: jnp.ndarray  # (size, size) the OGM observed at time t
    # How the episode ended (both False while it runs). A step of an ended episode is a no-op.
    terminated: jnp.ndarray  # bool: a collision (the only terminal end)
    truncated: jnp.ndarray  # bool: the time limit or the end of the road


def ego_box(ego: EgoState, params: EnvParams) -> jnp.ndarray:
    """World box (5,) of the ego footprint."""
    lay = params.layout
    x, y, yaw = road.frenet_to_world(ego.s, ego.l, lay)
    return jnp.stack([x, y, yaw + ego.heading, 0.5 * lay.ego.length, 0.5 * lay.ego.width])


def obstacles(state: EnvState, t, params: EnvParams) -> ogm.Obstacles:
    """The obstacles at time t (s), world frame: pedestrians as walked so far, the static boxes,
    then the jam car (where the scene has one) at its place at t."""
    lay = params.layout
    centres, on = actors.pedestrian_positions(state.peds, t)
    k = 0 if lay.barrier is None else 1
    radius = 0.0 if lay.pedestrians is None else lay.pedestrians.radius
    boxes, box_on = state.boxes, state.box_on
    if state.vehicle is not None:
        boxes = jnp.concatenate([boxes, actors.vehicle_box(state.vehicle, t, lay)[None]])
        box_on = jnp.concatenate([box_on, actors.vehicle_present(state.vehicle, t, lay)[None]])
    return ogm.Obstacles(
        ped_centres=centres,
        ped_radius=jnp.asarray(radius, jnp.float32),
        ped_on=on,
        boxes=boxes,
        box_on=box_on,
        barrier_centres=state.barrier_centre[None][:k],
        barrier_radii=state.barrier_radius[None][:k],
    )
