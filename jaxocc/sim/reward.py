"""The paper's reward (its Eqs. for r_m, r_c and r), exactly.

    r_m = v                            if v <= v_lim
          max(0, v - (v - v_lim)^2)    otherwise
    r_c = -a^2 - |l|
    r   = 0 on collision, else 1 + r_m + r_c

v is the speed at the end of the step (m/s), a the step's mean acceleration (m/s^2),
l the lateral offset from the lane centre at the end of the step (m).
"""
from __future__ import annotations

import jax.numpy as jnp


def mobility_reward(v, v_lim):
    """r_m: linear in v up to v_lim, then falling quadratically, never below 0."""
    return jnp.where(v <= v_lim, v, jnp.maximum(0.0, v - (v - v_lim) ** 2))


def comfort_reward(a, l):
    """r_c = -a^2 - |l|."""
    return -(a**2) - jnp.abs(l)


def reward(v, a, l, collision, v_lim):
    """r = 0 on collision, else 1 + r_m + r_c."""
    return jnp.where(collision, 0.0, 1.0 + mobility_reward(v, v_lim) + comfort_reward(a, l))
