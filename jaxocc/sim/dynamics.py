"""Ego motion in the Frenet frame of its lane: the paper's trajectory parameterisation.

An action (v_f, l_f) is a trajectory from the current (v0, l0): over the step, speed and lateral
offset follow first-order exponentials towards v_f and l_f with time constants tau_v and tau_l,
integrated exactly on each sub-step, then limited:

- the acceleration is clipped to [-brake_max, accel_max] (m/s^2) and the speed at 0, so a
  negative v_f brakes harder without ever reversing;
- the lateral rate |dl/dt| is at most lateral_ratio * v, so a stopped car cannot slide sideways.

s advances at the speed v (m/s along the centre line).
"""
from __future__ import annotations

import jax.numpy as jnp
from flax import struct

from jaxocc.checks import NON_NEGATIVE, POSITIVE, POSITIVE_INT, Pair, check_fields


@struct.dataclass
class DynamicsParams:
    """Ego motion constants and the action ranges."""

    step_seconds: float = 1.0  # one RL step (s)
    n_substeps: int = struct.field(pytree_node=False, default=10)  # integration sub-steps per step
    tau_v: float = 1.0  # speed time constant (s)
    tau_l: float = 1.0  # lateral time constant (s)
    accel_max: float = 3.0  # m/s^2
    brake_max: float = 8.0  # m/s^2, deceleration limit (positive)
    lateral_ratio: float = 0.3  # max |dl/dt| / v
    v_f_range: tuple = (-6.0, 20.0)  # m/s; v_f < 0 brakes harder
    l_f_range: tuple = (-1.5, 1.5)  # m, left positive

    def validate(self) -> "DynamicsParams":
        """Raise ValueError naming a field out of its range (traced values pass); return self."""
        return check_fields(self, RANGES, "dynamics.")


RANGES = dict(step_seconds=POSITIVE, n_substeps=POSITIVE_INT, tau_v=POSITIVE, tau_l=POSITIVE, accel_max=POSITIVE,
              brake_max=POSITIVE, lateral_ratio=NON_NEGATIVE, v_f_range=Pair(), l_f_range=Pair())


@struct.dataclass
class EgoState:
    """Ego pose in the Frenet frame: s (m), l (m), v (m/s) and heading relative to the lane (rad)."""

    s: jnp.ndarray
    l: jnp.ndarray
    v: jnp.ndarray
    heading: jnp.ndarray


def clip_action(action, p: DynamicsParams):
    """The action (2,) clipped into the box v_f_range x l_f_range."""
    lo = jnp.array([p.v_f_range[0], p.l_f_range[0]])
    hi = jnp.array([p.v_f_range[1], p.l_f_range[1]])
    return jnp.clip(action, lo, hi)


def substep(ego: EgoState, action, p: DynamicsParams) -> EgoState:
    """Advance the ego by one sub-step of step_seconds / n_substeps towards action (v_f, l_f)."""
    h = p.step_seconds / p.n_substeps
    v_f, l_f = action[0], action[1]
    accel = (v_f - ego.v) * (1.0 - jnp.exp(-h / p.tau_v)) / h
    accel = jnp.clip(accel, -p.brake_max, p.accel_max)
    v = jnp.maximum(ego.v + accel * h, 0.0)
    v_mean = 0.5 * (ego.v + v)
    rate = (l_f - ego.l) * (1.0 - jnp.exp(-h / p.tau_l)) / h
    limit = p.lateral_ratio * v_mean
    rate = jnp.clip(rate, -limit, limit)
    # |rate| <= lateral_ratio * v_mean, so the ratio is bounded and 0 when stopped.
    heading = jnp.arctan(rate / jnp.maximum(v_mean, 1e-3))
    return EgoState(s=ego.s + v_mean * h, l=ego.l + rate * h, v=v, heading=heading)
