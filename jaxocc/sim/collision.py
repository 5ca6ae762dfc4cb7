"""The collision model: whether (hard) or how probably (smooth mode) the ego touches an obstacle."""
from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxocc.sim import geometry, smooth
from jaxocc.sim.dynamics import EgoState
from jaxocc.sim.state import EnvParams, EnvState, ego_box, obstacles


def collides(state: EnvState, ego: EgoState, t, params: EnvParams):
    """Bool (): whether the ego footprint at `ego` touches any obstacle at time t (s)."""
    box = ego_box(ego, params)
    obs = obstacles(state, t, params)
    hit = jnp.any(obs.ped_on & geometry.box_circle_overlap(box, obs.ped_centres, obs.ped_radius))
    hit = hit | jnp.any(geometry.box_circle_overlap(box, obs.barrier_centres, obs.barrier_radii))
    if obs.boxes.shape[0]:
        overlap = jax.vmap(geometry.box_box_overlap, in_axes=(None, 0))(box, obs.boxes)
        hit = hit | jnp.any(obs.box_on & overlap)
    return hit


def collision_probability(state: EnvState, ego: EgoState, t, params: EnvParams):
    """P(collision) () of the ego at `ego` at time t: 0 or 1 (`collides`), or in the smooth mode
    with temperature > 0 the soft overlap (`jaxocc.sim.smooth.collision_probability`)."""
    return smooth.hard_or_soft(
        params, collides(state, ego, t, params).astype(jnp.float32),
        lambda: smooth.collision_probability(ego_box(ego, params), obstacles(state, t, params),
                                             params.temperature))
