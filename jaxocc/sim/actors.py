"""Actors and obstacles of a scene: pedestrians, the parked occluder, the barrier, the jam car.

Everything is placed from the `SceneLayout` and the difficulty (1..5, a traced int).

Pedestrians walk the path SUMO's persons walk in our network (`sumo_bridge.network`): they appear
at a random time t0 at a random point of the footway behind the occluder, walk along it to its
corner `FOOTWAY_CORNER` m before the crosswalk, cut across the sidewalk to the crosswalk's entry
at the road's edge, cross the whole road on one stripe and keep going `far_margin` past the far
edge, where they stop. Where SUMO's striping model puts a lone person (the footway's stripe, the
crossing's stripe) was measured in SUMO (`tests/test_sumo_scene_rules.py` checks it). The path
is a polyline; the state holds how far along it each has walked. They give way to a vehicle that
is in their way, standing or moving, as SUMO's persons do: a step that would bring a pedestrian
closer than `wait_margin` to the vehicle's footprint is not taken, so it waits where it is until
the vehicle has gone (`walk`). A vehicle that is not yet there they walk in front of: the driver
behind the van does not see them, and they do not look. Once it is on the crossing's junction,
they stop for it as SUMO's persons do (`crossing_blocked`, measured in SUMO: those on the ego
lane's part of the crossing stand, those before it wait at the road's edge, until its rear has
passed their stripe), and do not step onto the road in front of one whose front is near their
stripe, however slow (`entry_blocked`). Among themselves, as SUMO's persons do, one that catches up
with a slower one on the footway soon after that one appeared stands behind it for a moment
(`footway_holdups`), and then crosses beside it, a stripe nearer the crosswalk's centre line
(`step_aside`). For training, `vary_pedestrians` adds a variety about this walk (a start time
jitter, another stripe), domain randomisation with the range SUMO's persons show.

The curve's jam car stands in the ego lane until its jam clears at `clear_time`, then drives off
along the lane at `accel` up to `cruise_speed`: its position is a closed form of time
(`vehicle_s`), like a pedestrian's when nobody stands in its way.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from jaxocc.sim import geometry, road
from jaxocc.sim.scenes import SceneLayout


RUN_OUT = 30.0  # m past the road's end: where the driven-off jam car leaves the scene (and SUMO's run-out ends)
FOOTWAY_CORNER = 1.5  # m before the crosswalk's centre line where the footway turns toward it
FOOTWAY_STRIPE = -0.69  # m from the footway's centre line (l) of the stripe SUMO walks a lone person on
CROSSING_STRIPE = 1.04  # m past the crosswalk's centre line (s) of the stripe a lone person crosses on
# SUMO's persons stop for a vehicle on the crossing's junction (`crossing_blocked`), measured in our
# network (python -m benchmarks.pedestrians, its part 2, docs/pedestrians.md):
JUNCTION_MARGIN = 1.05  # m: netconvert's junction reaches this far past each side of the crosswalk
SUMO_DECEL = 4.5  # m/s^2: the ego's braking in SUMO's eyes (its vType's default decel)
BLOCK_AHEAD = -0.25  # m: a vehicle's braking front past (stripe + this) blocks a person on it
RELEASE_AHEAD = -1.0  # m: a person waiting at the road's edge goes once the braking front is short of (stripe + this)
ENTRY_AHEAD = 0.915  # m: a vehicle's front this close before a person's stripe keeps it off the road
STRIPE_WIDTH = 0.64  # m: SUMO's striping model's stripe (--pedestrian.striping.stripe-width default)
# SUMO's persons hold each other up on the footway (`footway_holdups`), measured in our network
# (python -m benchmarks.pedestrians, its part 1, docs/pedestrians.md):
HOLDUP_SEEN = 2.0  # s: a faster person that catches a slower one this soon after both are there is held
HOLDUP_TIME = 0.70  # s: how long it is held where it catches the slower one


@struct.dataclass
class Pedestrians:
    """n pedestrians: waypoints (n, K, 2) world m (a polyline), appearance time t0 (n,) s, speed
    (n,) m/s, and the distance walked along the path so far (n,) m."""

    waypoints: jnp.ndarray
    t0: jnp.ndarray
    speed: jnp.ndarray
    walked: jnp.ndarray


@struct.dataclass
class Vehicle:
    """The jam car: its centre's s (m) while it stands, when its jam clears (s), whether it is
    there this episode (bool)."""

    s0: jnp.ndarray
    clear_time: jnp.ndarray
    present: jnp.ndarray


def per_difficulty(values, difficulty):
    """values[difficulty - 1] of a 5-tuple, for a traced int difficulty in 1..5."""
    return jnp.stack([jnp.asarray(v, jnp.float32) for v in values])[difficulty - 1]


def _uniform(key, shape, bounds):
    lo, hi = bounds
    return lo + (hi - lo) * jax.random.uniform(key, shape)


def occluder_box(layout: SceneLayout, difficulty) -> jnp.ndarray:
    """Box (5,) of the parked occluder at the crossing's corner, right of the road."""
    gap = per_difficulty(layout.occluder.gap, difficulty)
    s = layout.occluder.end_s - 0.5 * layout.occluder.length
    l = layout.road.right_edge - gap - 0.5 * layout.occluder.width
    x, y, yaw = road.frenet_to_world(jnp.asarray(s, jnp.float32), l, layout)
    return jnp.stack([x, y, yaw, 0.5 * layout.occluder.length, 0.5 * layout.occluder.width])


def barrier_circle(layout: SceneLayout, difficulty):
    """The barrier along the inside of the curve: a solid disc (centre (2,), radius) about the
    centre of curvature, its rim `barrier_gap` inside the road's inner edge."""
    gap = per_difficulty(layout.barrier.gap, difficulty)
    radius = layout.road.curve_radius - layout.road.left_edge - gap
    return road.curvature_centre(layout), radius


def footway_centre(layout: SceneLayout, difficulty):
    """l (m) of the footway's centre line behind the occluder: the middle of the spawn band."""
    gap = per_difficulty(layout.occluder.gap, difficulty)
    back = layout.road.right_edge - gap - layout.occluder.width  # l of the occluder's far side
    d_lo, d_hi = layout.pedestrians.spawn_depth_range
    return back - 0.5 * (d_lo + d_hi)


def sample_pedestrians(key, layout: SceneLayout, difficulty) -> Pedestrians:
    """Random pedestrians for one episode (leading size layout.pedestrians.count; 0 where the
    scene has none): waypoints (n, 4, 2), the footway start, its corner, the crossing's entry and
    the far end."""
    if layout.pedestrians is None:
        return Pedestrians(waypoints=jnp.zeros((0, 4, 2)), t0=jnp.zeros((0,)), speed=jnp.zeros((0,)),
                           walked=jnp.zeros((0,)))
    n = layout.pedestrians.count
    k_x, k_t0, k_speed = jax.random.split(key, 3)
    corner = layout.crosswalk.s - FOOTWAY_CORNER
    start_s = _uniform(k_x, (n,), (layout.occluder.end_s - layout.occluder.length, corner))
    footway_l = footway_centre(layout, difficulty) + FOOTWAY_STRIPE
    cross_s = layout.crosswalk.s + CROSSING_STRIPE
    ones = jnp.ones((n,))
    s = jnp.stack([start_s, corner * ones, cross_s * ones, cross_s * ones], axis=1)
    l = jnp.stack([footway_l * ones, footway_l * ones, layout.road.right_edge * ones,
                   (layout.road.left_edge + layout.pedestrians.far_margin) * ones], axis=1)
    x, y, _ = road.frenet_to_world(s, l, layout)
    return Pedestrians(
        waypoints=jnp.stack([x, y], axis=-1),
        t0=_uniform(k_t0, (n,), layout.pedestrians.spawn_time_range),
        speed=_uniform(k_speed, (n,), layout.pedestrians.speed_range),
        walked=jnp.zeros((n,)),
    )


def vary_pedestrians(key, peds: Pedestrians, layout: SceneLayout, start_jitter, stripe_prob) -> Pedestrians:
    """The pedestrians' variety (domain randomisation against the JAX walk, for training): each
    pedestrian's t0 moved by U(start_jitter) s (kept >= 0), and with probability `stripe_prob` its
    crossing one stripe (STRIPE_WIDTH) nearer the crosswalk's centre line, as SUMO's persons vary
    about the JAX walk (python -m benchmarks.pedestrians). At (0, 0) and 0 the pedestrians are
    returned as they are, bit for bit."""
    n = peds.t0.shape[0]
    if layout.pedestrians is None or n == 0:
        return peds
    k_t, k_s = jax.random.split(key)
    t0 = jnp.maximum(peds.t0 + _uniform(k_t, (n,), start_jitter), 0.0)
    shift = jnp.where(jax.random.uniform(k_s, (n,)) < stripe_prob, -STRIPE_WIDTH, 0.0)
    # The crossing's waypoints (the entry and the far end); world x is s on the straight road.
    return peds.replace(t0=t0, waypoints=peds.waypoints.at[:, 2:, 0].add(shift[:, None]))


def _legs(peds: Pedestrians):
    """Each path's legs (n, K-1, 2), their lengths (n, K-1) and the distance walked where each
    leg starts (n, K-1)."""
    legs = peds.waypoints[:, 1:] - peds.waypoints[:, :-1]
    # safe_norm: a pedestrian whose legs have zero length (it stands still) keeps finite gradients.
    lengths = geometry.safe_norm(legs[..., 0], legs[..., 1])
    return legs, lengths, jnp.cumsum(lengths, axis=1) - lengths


def path_length(peds: Pedestrians):
    """Length (n,) m of each pedestrian's whole path."""
    return _legs(peds)[1].sum(axis=1)


def position_along(peds: Pedestrians, walked):
    """Centres (n, 2) after walking `walked` (n,) m along each path."""
    legs, lengths, starts = _legs(peds)
    f = jnp.clip((walked[:, None] - starts) / jnp.maximum(lengths, 1e-6), 0.0, 1.0)
    return peds.waypoints[:, 0] + jnp.sum(legs * f[..., None], axis=1)


def pedestrian_positions(peds: Pedestrians, t):
    """Centres (n, 2) and presence (n,) bool of the pedestrians at time t (s), as walked so far."""
    return position_along(peds, peds.walked), t >= peds.t0


def _on_junction_before(peds: Pedestrians, front, rear, layout: SceneLayout):
    """(each pedestrian's stripe s (n,) m, whether the vehicle of front and rear s `front`, `rear`
    (m) is on the crossing's junction with its rear not yet past the stripe's near side (n,)):
    where SUMO's crossing rules can hold a person at all."""
    cw = layout.crosswalk
    stripe = peds.waypoints[:, 2, 0]  # the crossing leg's s (the road is straight where there is one)
    on_junction = front > cw.s - 0.5 * cw.width - JUNCTION_MARGIN
    return stripe, on_junction & (rear < stripe - layout.pedestrians.radius)


def crossing_blocked(peds: Pedestrians, front, rear, speed, layout: SceneLayout, waiting=None):
    """(n,) bool: whether each pedestrian is held by SUMO's crossing rule for a vehicle along the
    ego lane whose front and rear are at s `front` and `rear` (m) at speed `speed` (m/s), at the
    start of the sub-step (SUMO's persons see the vehicle where it was). Measured in SUMO: once
    the vehicle's front is on the crossing's junction (past crosswalk.s - width / 2 -
    JUNCTION_MARGIN), a person whose stripe (s) its braking front (front + speed^2 / (2
    SUMO_DECEL)) is past stripe + BLOCK_AHEAD (0.25 m before it), and whose near side (stripe - radius) its rear has not
    yet passed, does not walk while it is on the ego lane's part of the crossing, and walks no
    further than the road's edge before it (`walk`). Pedestrians past the ego lane walk on.

    `waiting` (n,) bool marks those already waiting at the road's edge: they go only once the
    braking front is short of stripe + RELEASE_AHEAD (1 m before it), not as soon as it is short
    of stripe + BLOCK_AHEAD (measured in SUMO with the ego braking to a stop at the crossing:
    docs/pedestrians.md)."""
    stripe, in_play = _on_junction_before(peds, front, rear, layout)
    braking_front = front + speed * speed / (2.0 * SUMO_DECEL)
    margin = BLOCK_AHEAD if waiting is None else jnp.where(waiting, RELEASE_AHEAD, BLOCK_AHEAD)
    return in_play & (braking_front > stripe + margin)


def entry_blocked(peds: Pedestrians, front, rear, layout: SceneLayout):
    """(n,) bool: whether each pedestrian not yet on the road is kept off it by a vehicle along the
    ego lane whose front and rear are at s `front` and `rear` (m): SUMO's persons do not step onto
    the crossing while a vehicle on its junction has its front past stripe - ENTRY_AHEAD and its
    rear not past the stripe's near side, at any speed (measured in SUMO with the ego standing: a
    lone person on the 76.04 m stripe waits at the road's edge for a front at 75.15 m, crosses in
    front of one at 75.10 m). It adds to `crossing_blocked` where the ego is slow (below about
    2.4 m/s, where front + speed^2 / (2 SUMO_DECEL) can still be short of stripe + BLOCK_AHEAD)."""
    stripe, in_play = _on_junction_before(peds, front, rear, layout)
    return in_play & (front > stripe - ENTRY_AHEAD)


def footway_holdups(peds: Pedestrians):
    """(start (n,) s, duration (n,) s) of each pedestrian's hold-up on the footway: where its free
    walk (from t0 at its speed) catches a slower one ahead of it on the footway, before that one's
    corner and within HOLDUP_SEEN s of both being there, it stands for HOLDUP_TIME s (the earliest
    such catch; a duration of 0 where there is none). SUMO's persons do: one that comes up behind
    another on its stripe soon after that one appears has no time to step to another stripe and
    waits behind it; one that sees it coming passes on the next stripe (measured in SUMO,
    `benchmarks.pedestrians` part 1: caught within 2 s, 35 of 800 persons, enter the road 0.62 +-
    0.30 s after their JAX twins; caught later, 28, 0.25 +- 0.45 s). All footways share one line
    and its corner, so each walk is a line: at time t a pedestrian is L - speed (t - t0) m before
    the corner (L: its footway's length)."""
    n = peds.t0.shape[0]
    if n == 0:
        return jnp.zeros((0,)), jnp.zeros((0,))
    _, lengths, _ = _legs(peds)
    L, v, t0 = lengths[:, 0], peds.speed, peds.t0
    # i (rows) catches j (columns) where L_i - v_i (t - t0_i) = L_j - v_j (t - t0_j).
    dv = v[:, None] - v[None, :]
    faster = dv > 1e-6
    t_meet = (L[:, None] - L[None, :] + v[:, None] * t0[:, None] - v[None, :] * t0[None, :]) / jnp.where(faster, dv, 1.0)
    both = jnp.maximum(t0[:, None], t0[None, :])
    corner_j = t0 + L / jnp.maximum(v, 1e-6)
    caught = (faster & (t_meet >= both) & (t_meet <= corner_j[None, :]) & (t_meet - both < HOLDUP_SEEN)
              & ~jnp.eye(n, dtype=bool))
    start = jnp.min(jnp.where(caught, t_meet, jnp.inf), axis=1)
    held = jnp.isfinite(start)
    return jnp.where(held, start, 0.0), jnp.where(held, HOLDUP_TIME, 0.0)


def step_aside(peds: Pedestrians) -> Pedestrians:
    """The pedestrians with each one that `footway_holdups` holds up crossing one stripe
    (STRIPE_WIDTH) nearer the crosswalk's centre line: SUMO's persons held up behind another step
    aside to pass it and cross beside it (measured in SUMO, `benchmarks.pedestrians` part 1: of 35
    held up, 34 crossed one or two stripes nearer, 0.76 m on average)."""
    if peds.t0.shape[0] == 0:
        return peds
    shift = jnp.where(footway_holdups(peds)[1] > 0, -STRIPE_WIDTH, 0.0)
    # The crossing's waypoints (the entry and the far end); world x is s on the straight road.
    return peds.replace(waypoints=peds.waypoints.at[:, 2:, 0].add(shift[:, None]))


def walk(peds: Pedestrians, t_from, t_to, vehicle_box, layout: SceneLayout, crossing_vehicle=None) -> Pedestrians:
    """The pedestrians after walking from time t_from to t_to (s; a sub-step), each at its speed
    from its t0 on (less its hold-up on the footway, `footway_holdups`), giving way to the vehicle
    of footprint `vehicle_box` (5,) as SUMO's persons do to a vehicle on the crossing: a step that
    would bring a pedestrian closer than wait_margin to
    it is not taken (it waits there until the vehicle has moved away). A vehicle that arrives while
    a pedestrian is in its path hits it.

    `crossing_vehicle` (front s, rear s, speed) of the same vehicle at t_from, where given (the env
    gives the ego's), adds SUMO's crossing rules: a pedestrian held by `crossing_blocked` on the ego
    lane's part of the crossing stands, and one before the road held by it or by `entry_blocked`
    walks up to the road's edge (where, waiting, it goes by `crossing_blocked`'s release margin)."""
    if layout.pedestrians is None:
        return peds
    rule = layout.pedestrians
    begin = jnp.maximum(t_from, peds.t0)
    hold_start, hold = footway_holdups(peds)
    held = jnp.clip(jnp.minimum(t_to, hold_start + hold) - jnp.maximum(begin, hold_start), 0.0, None)
    active = jnp.clip(t_to - begin, 0.0, t_to - t_from) - jnp.minimum(held, jnp.clip(t_to - begin, 0.0, None))
    _, lengths, starts = _legs(peds)
    step = jnp.minimum(peds.walked + peds.speed * active, lengths.sum(axis=1))
    gap_now = geometry.box_circle_gap(vehicle_box, position_along(peds, peds.walked), rule.radius)
    gap_next = geometry.box_circle_gap(vehicle_box, position_along(peds, step), rule.radius)
    waits = (gap_next < rule.wait_margin) & (gap_next < gap_now)
    walked = jnp.where(waits, peds.walked, step)
    if crossing_vehicle is not None and layout.crosswalk is not None:
        front, rear, speed = crossing_vehicle
        entry = starts[:, 2]  # distance walked where the crossing leg starts (the road's edge)
        # Waiting at the road's edge (within 0.1 mm: the rule below stops a pedestrian exactly there).
        held = crossing_blocked(peds, front, rear, speed, layout, waiting=jnp.abs(peds.walked - entry) < 1e-4)
        kept_off = held | entry_blocked(peds, front, rear, layout)
        lane_end = entry + layout.road.lane_width  # the ego lane's far border along the crossing leg
        before = jnp.minimum(walked, jnp.maximum(entry, peds.walked))  # up to the edge, never back
        in_lane = (peds.walked >= entry) & (peds.walked < lane_end)
        walked = jnp.where(kept_off & (peds.walked <= entry), before, jnp.where(held & in_lane, peds.walked, walked))
    return peds.replace(walked=walked)


def sample_vehicle(key, layout: SceneLayout, substep) -> Vehicle:
    """The jam car of one episode: whether it is there, where it stands, when its jam clears
    (rounded up to the simulation's sub-step `substep` s, the grid on which SUMO ends a stop)."""
    sv = layout.stopped_vehicle
    k_on, k_s = jax.random.split(key)
    clear = _uniform(jax.random.fold_in(key, 2), (), sv.clear_time_range)
    return Vehicle(s0=_uniform(k_s, (), sv.s_range),
                   clear_time=jnp.ceil(clear / substep - 1e-4) * substep,
                   present=jax.random.uniform(k_on) < sv.prob)


def vehicle_s(veh: Vehicle, t, layout: SceneLayout):
    """(s (m), speed (m/s)) of the jam car's centre at time t (s): at s0 until its jam clears,
    then accelerating at `accel` to `cruise_speed` along the lane."""
    sv = layout.stopped_vehicle
    tau = jnp.maximum(t - veh.clear_time, 0.0)
    t_acc = sv.cruise_speed / sv.accel
    accelerating = tau < t_acc
    d = jnp.where(accelerating, 0.5 * sv.accel * tau * tau, sv.cruise_speed * (tau - 0.5 * t_acc))
    return veh.s0 + d, jnp.where(accelerating, sv.accel * tau, sv.cruise_speed)


def vehicle_present(veh: Vehicle, t, layout: SceneLayout):
    """Whether the jam car is in the scene at time t: this episode has one, and it has not yet
    driven RUN_OUT m past the road's end."""
    return veh.present & (vehicle_s(veh, t, layout)[0] < layout.road.length + RUN_OUT)


def vehicle_box(veh: Vehicle, t, layout: SceneLayout) -> jnp.ndarray:
    """Box (5,) of the jam car at time t (s), in the lane's centre heading along it."""
    s, _ = vehicle_s(veh, t, layout)
    x, y, yaw = road.frenet_to_world(s, 0.0, layout)
    sv = layout.stopped_vehicle
    return jnp.stack([x, y, yaw, 0.5 * sv.length, 0.5 * sv.width])
