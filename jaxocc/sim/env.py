"""The occlusion environment: gymnax's API over pure functions of dataclass state and params.

    env = jaxocc.make("pedestrian_crossing")
    params = env.default_params                      # or env.make_params(difficulty=3, ...)
    obs, state = env.reset(key, params)
    obs, state, reward, terminated, truncated, info = env.step(key, state, action, params)  # auto-reset
    obs, state, reward, terminated, info = env.step_env(key, state, action, params)         # no reset

A step composes the ego's motion (`dynamics`) on sub-steps with the collision model (`collision`),
the reward (`reward`) and the observation model (`observation`). Everything is jittable and
vmappable; batch with `jax.vmap`.
"""
from __future__ import annotations

import contextlib
import logging
import os
from typing import Dict, Tuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxocc.sim.gymnax_base import spaces

from jaxocc.sim import actors, collision, dynamics, observation, reward
from jaxocc.sim.dynamics import DynamicsParams, EgoState
from jaxocc.sim.environment import Environment
from jaxocc.sim.ogm import GridParams
from jaxocc.sim.scenes import N_DIFFICULTIES, SceneLayout, get_layout
from jaxocc.sim.state import TRAINING_VARIETY, EnvParams, EnvState, ego_box


ACTION_SHAPE = (2,)  # (v_f m/s, l_f m)
_INVALID_ACTION = ("jaxocc: the action contains NaN or inf. Actions must be finite (v_f m/s, l_f m); "
                   "check the policy's output.")


class InvalidActionError(FloatingPointError):
    """A non-finite action in checked mode."""


def _check_finite_callback(bad):
    if np.any(bad):
        raise InvalidActionError(_INVALID_ACTION)


class _DropCheckedModeLog(logging.Filter):
    """JAX logs a traceback for every failing debug callback; the checked mode's own error says it all."""

    def filter(self, record):
        return not (record.exc_info and isinstance(record.exc_info[1], InvalidActionError))


logging.getLogger("jax._src.debugging").addFilter(_DropCheckedModeLog())


@contextlib.contextmanager
def clear_errors():
    """Re-raise a checked-mode error of compiled code (JAX wraps it in a JaxRuntimeError, its
    message at the end of a traceback) as InvalidActionError with the message alone:

        with jaxocc.clear_errors():
            jax.block_until_ready(jax.jit(env.step)(key, state, action, params))
    """
    try:
        yield
    except jax.errors.JaxRuntimeError as e:
        if _INVALID_ACTION not in str(e):
            raise
        raise InvalidActionError(_INVALID_ACTION) from None


class Env(Environment):
    """One scene's environment. Build it with `jaxocc.make(scene)`."""

    def __init__(self, layout: SceneLayout, checked: bool = False):
        self.layout = layout.validate()
        self.checked = checked

    def __eq__(self, other) -> bool:  # equal envs behave alike: compiled programs keyed on one serve both
        return type(other) is type(self) and (other.layout, other.checked) == (self.layout, self.checked)

    def __hash__(self) -> int:
        return hash((type(self), self.layout, self.checked))

    @property
    def name(self) -> str:
        return self.layout.name

    # ------------------------------------------------------------------ params
    @property
    def default_params(self) -> EnvParams:
        return self.make_params()

    def make_params(self, difficulty=1, grid: GridParams | None = None, **fields) -> EnvParams:
        """EnvParams for this scene, validated. `fields` override EnvParams fields by name."""
        v_lim = self.layout.road.speed_limit
        dyn = fields.pop("dynamics", DynamicsParams(v_f_range=(-6.0, v_lim + 5.0)))
        if "temperature" in fields and "smooth" not in fields and not isinstance(fields["temperature"], jax.core.Tracer):
            fields["smooth"] = float(np.max(fields["temperature"])) > 0
        fields.setdefault("max_steps", self.layout.time_limit)
        params = EnvParams(
            layout=fields.pop("layout", self.layout),
            grid=grid if grid is not None else GridParams(),
            dynamics=dyn,
            difficulty=difficulty,
            **fields,
        )
        return self.check_params(params)

    def training_params(self, difficulty=1, grid: GridParams | None = None, **fields) -> EnvParams:
        """`make_params` with the pedestrians' variety on (`state.TRAINING_VARIETY`, where the
        scene has pedestrians; `fields` override it): the params a training run starts from."""
        if self.layout.pedestrians is not None:
            fields = {**TRAINING_VARIETY, **fields}
        return self.make_params(difficulty=difficulty, grid=grid, **fields)

    def check_params(self, params: EnvParams) -> EnvParams:
        """`params`, validated and checked to be EnvParams of this scene (else a clear error)."""
        if not isinstance(params, EnvParams):
            raise TypeError(f"params must be EnvParams, got {type(params).__name__}")
        if params.layout.name != self.layout.name:
            raise ValueError(
                f"params are for scene {params.layout.name!r} but this env is {self.layout.name!r}: make them "
                f"with jaxocc.make({params.layout.name!r}), or pass a layout of {self.layout.name!r}"
            )
        return params.validate()

    def check_state(self, state, params: EnvParams) -> None:
        """Raise TypeError unless `state` is an EnvState, ValueError unless its actors are those
        of the scene of `params` (a state from another scene's env)."""
        if not isinstance(state, EnvState):
            raise TypeError(f"state must be an EnvState (from env.reset), got {type(state).__name__}")
        lay = params.layout

        def actors_of(peds, boxes, jam):
            return f"{peds} pedestrians, {boxes} occluder{'s' * (boxes != 1)} and {'a' if jam else 'no'} jam car"

        want = actors_of(0 if lay.pedestrians is None else lay.pedestrians.count, int(lay.occluder is not None),
                         lay.stopped_vehicle is not None)
        got = actors_of(jnp.shape(state.peds.t0)[-1], jnp.shape(state.boxes)[-2], state.vehicle is not None)
        if got != want:
            raise ValueError(f"the state is not one of scene {lay.name!r}: it has {got}, the scene {want}; "
                             "step a state that this env's reset made")

    # ------------------------------------------------------------------ checked mode
    def _checking(self, *args) -> bool:
        """Whether this call is checked mode's eager case (not under a trace): it blocks on the
        result and re-raises an invalid action as InvalidActionError (`clear_errors`)."""
        return self.checked and not any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(args))

    def reset(self, key, params=None):
        if not self._checking(key):
            return super().reset(key, params)
        with clear_errors():
            return jax.block_until_ready(super().reset(key, params))

    def step_env(self, key, state, action, params=None):
        if not self._checking(state, action):
            return super().step_env(key, state, action, params)
        with clear_errors():
            return jax.block_until_ready(super().step_env(key, state, action, params))

    def step(self, key, state, action, params=None):
        if not self._checking(state, action):
            return super().step(key, state, action, params)
        with clear_errors():
            return jax.block_until_ready(super().step(key, state, action, params))

    # ------------------------------------------------------------------ spaces
    def observation_space(self, params: EnvParams) -> spaces.Box:
        """(size, size, 4): OGM, OGM, road in [0, 1]; the speed plane v / speed_scale in [0,
        max(1, v_f max / speed_scale)] (the speed never exceeds the largest target)."""
        shape = (params.grid.size, params.grid.size, 4)
        speed_high = max(1.0, params.dynamics.v_f_range[1] / params.speed_scale)
        high = np.ones(shape, np.float32)
        high[..., 3] = speed_high
        return spaces.Box(0.0, jnp.asarray(high), shape, jnp.float32)

    def action_space(self, params: EnvParams) -> spaces.Box:
        """(v_f m/s, l_f m) in the box actions are clipped into."""
        dyn = params.dynamics
        low = jnp.array([dyn.v_f_range[0], dyn.l_f_range[0]], jnp.float32)
        high = jnp.array([dyn.v_f_range[1], dyn.l_f_range[1]], jnp.float32)
        return spaces.Box(low, high, (2,), jnp.float32)

    @property
    def num_actions(self) -> int:
        return 2

    def is_truncated(self, state: EnvState, params: EnvParams):
        """The time limit or the end of the road (both truncations)."""
        return state.truncated

    # ------------------------------------------------------------------ the step's pieces
    def initial_state(self, key, params: EnvParams) -> EnvState:
        """A new episode's state, before anything is observed (its `ogm` is not yet set)."""
        lay = params.layout
        difficulty = jnp.clip(jnp.asarray(params.difficulty, jnp.int32), 1, N_DIFFICULTIES)
        k_v, k_ped, k_veh = jax.random.split(key, 3)
        lo, hi = lay.ego.speed0_range
        v0 = lo + (hi - lo) * jax.random.uniform(k_v)
        zero = jnp.zeros((), jnp.float32)
        ego = EgoState(s=zero, l=zero, v=v0, heading=zero)

        boxes, box_on = [], []
        if lay.occluder is not None:
            boxes.append(actors.occluder_box(lay, difficulty))
            box_on.append(jnp.array(True))
        if lay.barrier is not None:
            centre, radius = actors.barrier_circle(lay, difficulty)
        else:
            centre, radius = jnp.zeros(2), zero
        return EnvState(
            ego=ego,
            accel=zero,
            t=jnp.zeros((), jnp.int32),
            difficulty=difficulty,
            peds=actors.step_aside(actors.vary_pedestrians(
                jax.random.fold_in(k_ped, 1), actors.sample_pedestrians(k_ped, lay, difficulty), lay,
                params.ped_start_jitter, params.ped_stripe_prob)),
            boxes=jnp.stack(boxes) if boxes else jnp.zeros((0, 5)),
            box_on=jnp.stack(box_on) if box_on else jnp.zeros((0,), bool),
            barrier_centre=centre,
            barrier_radius=jnp.asarray(radius, jnp.float32),
            vehicle=None if lay.stopped_vehicle is None else actors.sample_vehicle(
                k_veh, lay, params.dynamics.step_seconds / params.dynamics.n_substeps),
            ogm=jnp.zeros((params.grid.size, params.grid.size)),
            terminated=jnp.zeros((), bool),
            truncated=jnp.zeros((), bool),
        )

    def observe(self, state: EnvState, params: EnvParams, first=False) -> Tuple[jnp.ndarray, EnvState]:
        """(obs, state with its `ogm` updated): `jaxocc.sim.observation.observe`."""
        return observation.observe(state, params, first)

    def transition(
        self, key, state: EnvState, action, params: EnvParams
    ) -> Tuple[EnvState, jnp.ndarray, jnp.ndarray, Dict[str, jnp.ndarray]]:
        """One step (step_seconds) under action (v_f m/s, l_f m) without the observation:
        (state, reward, terminated, info). The state's `ogm` is still the previous step's.

        A state of another scene raises ValueError (`check_state`). The action (2,) is clipped
        into the action space; another shape raises ValueError. A
        non-finite action raises in checked mode; otherwise it is replaced by "hold speed and
        offset" and info["invalid_action"] is set. A step of an episode that has ended is a no-op:
        the state stays, the reward is 0, terminated / truncated repeat, info["episode_over"] is
        set (`step_env` then observes the ended scene again, its previous-OGM frame now the
        current one). `key` is unused (the scene is random only at reset).
        """
        del key
        self.check_state(state, params)
        dyn, lay = params.dynamics, params.layout
        action = jnp.asarray(action, jnp.float32)
        if action.shape != ACTION_SHAPE:
            raise ValueError(f"the action must have shape {ACTION_SHAPE} = (v_f m/s, l_f m) per env, got shape "
                             f"{action.shape}; batch envs with jax.vmap")
        invalid = ~jnp.all(jnp.isfinite(action))
        if self.checked:
            jax.debug.callback(_check_finite_callback, invalid)
        hold = jnp.stack([state.ego.v, state.ego.l])
        action = jnp.where(invalid, hold, dynamics.clip_action(jnp.nan_to_num(action), dyn))

        h = dyn.step_seconds / dyn.n_substeps
        t_start = state.t.astype(jnp.float32) * dyn.step_seconds

        def body(carry, k):
            ego, peds, survival = carry
            new = dynamics.substep(ego, action, dyn)
            t_to = t_start + (k + 1) * h
            # Pedestrians walk on, giving way to the ego where it stands, and on the crossing to
            # the ego as it was at the sub-step's start (SUMO's crossing rule; `actors.walk`).
            half = 0.5 * lay.ego.length
            peds = actors.walk(peds, t_to - h, t_to, ego_box(new, params), lay,
                               crossing_vehicle=(ego.s + half, ego.s - half, ego.v))
            p = collision.collision_probability(state.replace(peds=peds), new, t_to, params)
            # Freeze the ego once it has surely collided (the hard mode's first colliding sub-step).
            ego = jax.tree.map(lambda a, b: jnp.where(survival <= 0.0, a, b), ego, new)
            return (ego, peds, survival * (1.0 - p)), None

        (ego, peds, survival), _ = jax.lax.scan(
            body, (state.ego, state.peds, jnp.ones((), jnp.float32)), jnp.arange(dyn.n_substeps)
        )
        over = state.terminated | state.truncated
        live = ~over
        collided = (survival <= 0.0) & live
        accel = (ego.v - state.ego.v) / dyn.step_seconds
        # Only a collision is terminal; the end of the road, like the time limit, is a truncation
        # (the drive goes on beyond the scene: a learner bootstraps there). `success` marks it.
        success = (ego.s >= lay.road.length) & ~collided & live
        terminated = jnp.where(over, state.terminated, collided)
        t = state.t + 1
        truncated = jnp.where(over, state.truncated, ((t >= params.max_steps) | success) & ~terminated)
        # The expected reward: 0 on collision, so the hard mode's reward where p is 0 or 1.
        r = jnp.where(over, 0.0, survival * reward.reward(ego.v, accel, ego.l, False, lay.road.speed_limit))
        moved = state.replace(ego=ego, peds=peds, accel=accel, t=t, terminated=terminated, truncated=truncated)
        new = jax.tree.map(lambda old, now: jnp.where(over, old, now), state, moved)
        info = {
            "speed": new.ego.v,
            "accel": new.accel,
            "lateral_offset": new.ego.l,
            "progress": new.ego.s,
            "collision": collided,
            "collision_prob": jnp.where(over, 0.0, 1.0 - survival),  # 0 or 1 but in the smooth mode
            "success": success,
            "terminated": terminated,
            "truncated": truncated,
            "difficulty": state.difficulty,
            "invalid_action": invalid,
            "episode_over": over,
        }
        return new, r, terminated, info


def make(scene: str, checked: bool | None = None) -> Env:
    """The environment of scene `scene` ("pedestrian_crossing" or "curved_road").

    checked=True (or the environment variable JAXOCC_CHECKED=1) raises on a non-finite action,
    inside jit and vmap too, instead of replacing it.
    """
    if checked is None:
        checked = os.environ.get("JAXOCC_CHECKED", "0") not in ("", "0")
    return Env(get_layout(scene), checked=checked)
