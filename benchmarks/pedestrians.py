"""What do SUMO's persons do at the crossing that the JAX pedestrians do not? The stripes they take
on the footway and the crossing when others are there, and the spread of their timing and speed.

    python -m benchmarks.pedestrians [--scenes 200] [--trials 280] [--seed 0]
        [--out benchmarks/results/pedestrians.json]

Part 1, the persons among themselves:

For each of --scenes random crossing scenes (difficulty 5, the JAX env's own draw from the seed),
the real `SumoEnv` runs 25 s of 0.1 s SUMO steps with the ego parked 175 m down the road (nobody
in the persons' way but each other), recording every person's position on every step; the JAX
pedestrians of the same scene walk the same 25 s (`jaxocc.sim.actors.walk`, sub-step by
sub-step, the same far ego). Per person it measures:
- its lateral place on the crossing (the mean s of its centre while it is on the road, against
  the JAX path's `crosswalk.s + CROSSING_STRIPE`, and against its JAX twin's, which
  `actors.step_aside` may have moved), and on the footway (its mean l there, against
  the JAX `footway_centre + FOOTWAY_STRIPE`); the stripe = that offset / SUMO's stripe width;
- when it enters the road (its centre past the near edge) and leaves it (past the far edge),
  against the JAX pedestrian of the same scene, and its speed across the road against its
  sampled speed.
Each person is put in one of two groups: "alone" where no other person is on the crossing or
within 3 m of it when it reaches the road, "with others" otherwise; a third group, "held up", holds
those the JAX walk holds up behind a slower one on the footway (`actors.footway_holdups`). Beside
each entry gap is the gap against the free walk (the JAX path with neither the hold-up nor
`actors.step_aside`, its closed form t0 + length to the road's edge / speed).

Part 2, a person and a vehicle on the crossing: --trials runs of one lone person (speed 1.2-1.8
m/s) and the ego driving through the crossing at a constant speed (2 to 10 m/s), timed so that it
reaches the crosswalk from 2.5 s before to 2.3 s after the person reaches the road. On every
sub-step it records whether the person moved, where the ego's front and rear were before the
step, and the person's l; the same trial replayed in JAX (`actors.walk` with the env's
`crossing_vehicle`) gives the JAX person's l. Per ego speed it prints where SUMO's person stopped
(the least front, SUMO-step before, at which a person on the ego lane stood) and was released
(the greatest rear at which it still stood), and how often the JAX person is within 0.3 m of
SUMO's (all sub-steps the person spends near the road).

Part 3, a person and a standing ego: the ego stands with its front at each of FRONTS (m along
the road; the crosswalk spans 73-77 m, the JAX stripe is at 76.04 m) while a lone person of part
2's trials 0, 7 and 14 walks to the crossing: how far it gets (its greatest l in 16 s: past 8 m it
crossed, at -1.75 m it waited at the road's edge), in SUMO and in JAX.

Part 4, a person waiting at the road's edge for a braking ego: part 2's lone person of trial 0
and the ego at 10 m/s braking to a stop and moving 0.8 m left from 0.95 s before the person
reaches the edge, its front then at 65-73 m (BRAKE_OFFSETS, 0.2 m apart), as the aware planner
does in its episode 112 (`braking_trial`): on every SUMO step on which the person starts at
the edge, whether it steps onto the road, against the JAX rules' verdict (wait or go) with the
release margin for a waiting person (`actors.RELEASE_AHEAD`) and without it.

Prints the four tables and writes the summaries, part 1's per-person rows and parts 3's and 4's
rows as JSON.
"""
from __future__ import annotations

import argparse
import sys
import json
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxocc.files import atomic_write, check_writable
from jaxocc.sim import actors
from jaxocc.sim.state import ego_box

STRIPE_WIDTH = 0.64  # m: SUMO's --pedestrian.striping.stripe-width default
SECONDS = 25.0  # s walked per scene: every person has crossed by then (t0 <= 8 s, >= 1 m/s)
EGO_S = 250.0  # m: where the ego is parked, out of everyone's way
COMPANY = 3.0  # m: another person this close (or on the crossing) when one reaches the road


def jax_tracks(env, params, scene, steps: int, dt: float) -> np.ndarray:
    """(steps, n, 2) JAX pedestrians' centres after each sub-step of `scene` (ego parked)."""
    lay = params.layout
    box = ego_box(scene.ego, params)

    def body(peds, k):
        peds = actors.walk(peds, k * dt, (k + 1) * dt, box, lay)
        return peds, actors.position_along(peds, peds.walked)

    return jax.lax.scan(body, scene.peds, jnp.arange(steps, dtype=jnp.float32))[1]


def crossings(track: np.ndarray, lay, dt: float) -> dict:
    """Of one person's (steps, 2) track (NaN before it appears): when it enters and leaves the
    road (s, interpolated), its mean s on the road, its mean l on the footway."""
    y, x = track[:, 1], track[:, 0]
    on = np.isfinite(y)
    out = {}
    for name, edge in (("enter", lay.road.right_edge), ("leave", lay.road.left_edge)):
        past = np.flatnonzero(on & (y > edge))
        if past.size == 0 or past[0] == 0 or not on[past[0] - 1]:
            out[name] = None
            continue
        k = past[0]
        f = (edge - y[k - 1]) / max(y[k] - y[k - 1], 1e-9)
        out[name] = float((k + f) * dt)  # track[k] is after sub-step k + 1, i.e. at time (k + 1) dt
    road = on & (y > lay.road.right_edge + 0.5) & (y < lay.road.left_edge - 0.5)
    out["cross_s"] = float(x[road].mean()) if road.any() else None
    foot = on & (x < lay.crosswalk.s - actors.FOOTWAY_CORNER - 0.5)
    out["footway_l"] = float(y[foot].mean()) if foot.any() else None
    return out


def company(tracks: np.ndarray, i: int, k: int, lay) -> int:
    """How many others are on the crossing (road or its entry zone) or within COMPANY m of person
    i at step k."""
    p = tracks[k, i]
    others = np.delete(tracks[k], i, axis=0)
    ok = np.isfinite(others[:, 0])
    near = ok & (np.linalg.norm(others - p, axis=1) < COMPANY)
    on_crossing = ok & (others[:, 1] > lay.road.right_edge - 1.0) & (others[:, 1] < lay.road.left_edge)
    return int(np.sum(near | on_crossing))


def measure(n_scenes: int, seed: int, log=print) -> list:
    from sumo_bridge import SumoEnv

    rows = []
    with SumoEnv("pedestrian_crossing", difficulty=5) as env:
        params, lay = env.params, env.layout
        dt = env.step_length
        steps = int(round(SECONDS / dt))
        jax_walk = jax.jit(lambda sc: jax_tracks(env.jax_env, params, sc, steps, dt))
        lone_l = float(actors.footway_centre(lay, 5)) + actors.FOOTWAY_STRIPE
        lone_s = lay.crosswalk.s + actors.CROSSING_STRIPE
        t = env.traci
        start = time.time()
        for sc in range(n_scenes):
            scene = env.sample_scene(key=jax.random.fold_in(jax.random.PRNGKey(seed), sc))
            scene = scene.replace(ego=scene.ego.replace(s=jnp.float32(EGO_S), v=jnp.float32(0.0)))
            env.reset(seed=sc, scene=scene)
            n = lay.pedestrians.count
            sumo = np.full((steps, n, 2), np.nan)
            for k in range(steps):
                env.move_ego(scene.ego)
                t.simulationStep()
                for pid in t.person.getIDList():
                    sumo[k, int(pid[3:])] = t.person.getPosition(pid)
            jx = np.asarray(jax_walk(scene))
            t0 = np.asarray(scene.peds.t0)
            holdup = np.asarray(actors.footway_holdups(scene.peds)[1])
            # The free walk's entry (no hold-up, no step aside, nobody in the way): t0 + the path's
            # length to the road's edge on the JAX stripe / speed.
            wp = np.asarray(scene.peds.waypoints.at[:, 2:, 0].set(lone_s))
            to_edge = np.linalg.norm(wp[:, 1] - wp[:, 0], axis=1) + np.linalg.norm(wp[:, 2] - wp[:, 1], axis=1)
            free_enter = t0 + to_edge / np.asarray(scene.peds.speed)
            for i in range(n):
                # The JAX track from the pedestrian's t0 on (its position before is its start).
                jtrack = jx[:, i].copy()
                jtrack[(np.arange(steps) + 1) * dt < t0[i]] = np.nan
                s_, j_ = crossings(sumo[:, i], lay, dt), crossings(jtrack, lay, dt)
                entry_k = None if s_["enter"] is None else min(int(s_["enter"] / dt), steps - 1)
                speed = float(scene.peds.speed[i])
                row = {"scene": sc, "ped": i, "t0": float(t0[i]), "speed": speed, "holdup": float(holdup[i]),
                       "others": None if entry_k is None else company(sumo, i, entry_k, lay),
                       "sumo": s_, "jax": j_}
                if s_["cross_s"] is not None:
                    row["crossing_offset"] = s_["cross_s"] - lone_s
                    if j_["cross_s"] is not None:
                        row["crossing_vs_jax"] = s_["cross_s"] - j_["cross_s"]
                if s_["footway_l"] is not None:
                    row["footway_offset"] = s_["footway_l"] - lone_l
                for name in ("enter", "leave"):
                    if s_[name] is not None and j_[name] is not None:
                        row[f"{name}_gap"] = s_[name] - j_[name]
                if s_["enter"] is not None:
                    row["enter_gap_free_walk"] = s_["enter"] - float(free_enter[i])
                if s_["enter"] is not None and s_["leave"] is not None:
                    row["cross_speed_ratio"] = (lay.road.left_edge - lay.road.right_edge) / (
                        s_["leave"] - s_["enter"]) / speed
                rows.append(row)
            if (sc + 1) % 25 == 0:
                log(f"  {sc + 1}/{n_scenes} scenes ({time.time() - start:.0f} s)")
    return rows


SPEEDS = (2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)  # m/s: the ego's speeds in part 2


def vehicle_trial(env, trial: int):
    """Part 2's scene `trial`: one lone person, the ego at a constant speed (its EnvState, speed)."""
    lay = env.layout
    v = SPEEDS[trial % len(SPEEDS)]
    base = env.sample_scene(trial)
    speed = 1.2 + 0.6 * ((trial * 7) % 10) / 10
    peds = base.peds.replace(t0=jnp.asarray([0.0] + [1e6] * (lay.pedestrians.count - 1), jnp.float32),
                             speed=jnp.full((lay.pedestrians.count,), speed, jnp.float32),
                             # the lone person's own path: the footway 1 m before its corner, the JAX stripe
                             # (the scene's draw may have stepped it aside, `actors.step_aside`)
                             waypoints=base.peds.waypoints.at[0, 0, 0].set(lay.crosswalk.s - actors.FOOTWAY_CORNER - 1.0)
                             .at[:, 2:, 0].set(lay.crosswalk.s + actors.CROSSING_STRIPE))
    t_ped = 7.5 / speed + (trial // len(SPEEDS)) % 40 * 0.12 - 2.5  # s: from 2.5 s early to 2.3 s late
    s0 = lay.crosswalk.s - 0.5 * lay.crosswalk.width - 0.5 * lay.ego.length - v * t_ped
    return base.replace(peds=peds, ego=base.ego.replace(s=jnp.float32(s0), l=jnp.float32(0.0), v=jnp.float32(v))), v


def jax_vehicle_tracks(params, scene, v, steps: int, crossing_rule: bool = True):
    """(steps,) the JAX person's l after each sub-step of a part-2 trial, as the env walks it
    (without SUMO's crossing rule where `crossing_rule` is False: the walk before issue 29)."""
    from jaxocc.sim import dynamics

    lay, half = params.layout, 0.5 * params.layout.ego.length
    action = jnp.stack([v, jnp.float32(0.0)])
    h = params.dynamics.step_seconds / params.dynamics.n_substeps

    def body(carry, k):
        ego, peds = carry
        new = dynamics.substep(ego, action, params.dynamics)
        vehicle = (ego.s + half, ego.s - half, ego.v) if crossing_rule else None
        peds = actors.walk(peds, k * h, (k + 1) * h, ego_box(new, params), lay, crossing_vehicle=vehicle)
        return (new, peds), actors.position_along(peds, peds.walked)[0, 1]

    return jax.lax.scan(body, (scene.ego, scene.peds), jnp.arange(steps, dtype=jnp.float32))[1]


def measure_vehicle(trials, log=print) -> list:
    """Part 2's sub-step rows of the trials `trials` (an int n: trials 0..n-1; or their indices)."""
    from sumo_bridge import SumoEnv

    rows = []
    with SumoEnv("pedestrian_crossing", difficulty=5) as env:
        params, lay, t = env.params, env.layout, env.traci
        dyn = params.dynamics
        steps = 16 * dyn.n_substeps
        replay = jax.jit(lambda sc, v: jax_vehicle_tracks(params, sc, v, steps))
        before = jax.jit(lambda sc, v: jax_vehicle_tracks(params, sc, v, steps, crossing_rule=False))
        trials = list(range(trials)) if isinstance(trials, int) else list(trials)
        for done, trial in enumerate(trials, start=1):
            scene, v = vehicle_trial(env, trial)
            env.reset(seed=trial, scene=scene)
            jy = np.asarray(replay(scene, jnp.float32(v)))
            jy_before = np.asarray(before(scene, jnp.float32(v)))
            ego, action, prev = env._ego, jnp.asarray([v, 0.0], jnp.float32), None
            for k in range(steps):
                s_before = float(ego.s)
                ego = env.advance(ego, action)
                pos = t.person.getPosition("ped0") if "ped0" in t.person.getIDList() else None
                if pos is not None and prev is not None and -2.5 < prev[1] < 3.0:
                    rows.append({"trial": trial, "k": k, "v": v, "front": s_before + 0.5 * lay.ego.length,
                                 "rear": s_before - 0.5 * lay.ego.length, "l": prev[1],
                                 "moved": bool(np.hypot(pos[0] - prev[0], pos[1] - prev[1]) > 1e-3),
                                 "held_by_harness": "ped0" in env._held, "sumo_l": pos[1], "jax_l": float(jy[k]),
                                 "jax_l_without_rule": float(jy_before[k])})
                prev = pos
            if done % 70 == 0:
                log(f"  {done}/{len(trials)} trials")
    return rows


FRONTS = (74.5, 75.0, 75.1, 75.15, 75.25, 75.5, 76.0, 76.5)  # m: part 3's standing fronts


def measure_standing(fronts=FRONTS, trials=(0, 7, 14), log=print) -> list:
    """Part 3's rows: per front and trial, the greatest l SUMO's person and the JAX person reach
    in 16 s beside the ego standing with its front at `front` (m)."""
    from sumo_bridge import SumoEnv

    rows = []
    with SumoEnv("pedestrian_crossing", difficulty=5) as env:
        params, lay, t = env.params, env.layout, env.traci
        steps = 16 * params.dynamics.n_substeps
        replay = jax.jit(lambda sc: jax_vehicle_tracks(params, sc, jnp.float32(0.0), steps))
        for front in fronts:
            for trial in trials:
                scene, _ = vehicle_trial(env, trial)
                scene = scene.replace(ego=scene.ego.replace(s=jnp.float32(front - 0.5 * lay.ego.length),
                                                            v=jnp.float32(0.0)))
                env.reset(seed=trial, scene=scene)
                ego, action, sumo_l = env._ego, jnp.zeros(2, jnp.float32), []
                for _ in range(steps):
                    ego = env.advance(ego, action)
                    if "ped0" in t.person.getIDList():
                        sumo_l.append(t.person.getPosition("ped0")[1])
                rows.append({"front": float(front), "trial": trial, "sumo_max_l": float(max(sumo_l)),
                             "jax_max_l": float(np.max(np.asarray(replay(scene))))})
        log(f"  part 3: {len(rows)} standing trials")
    return rows


BRAKE_OFFSETS = tuple(round(-4.0 + 0.2 * i, 1) for i in range(41))  # m: part 4's ego start offsets


def braking_trial(env, offset: float):
    """Part 4's scene: part 2's lone person of trial 0 and the ego at 10 m/s, which from 0.95 s
    before the person's free walk reaches the road's edge (its front then at 69 m + `offset`)
    drives as the aware planner does in its episode 112: it brakes (v_f = 0) and moves 0.8 m left
    for 2 s, then drives off at 15.8 m/s. Returns (scene, the braking time s)."""
    scene, _ = vehicle_trial(env, 0)
    legs = actors._legs(scene.peds)[1][0]
    t_brake = float(scene.peds.t0[0] + (legs[0] + legs[1]) / scene.peds.speed[0]) - 0.95
    s0 = 69.0 + offset - 0.5 * env.layout.ego.length - 10.0 * t_brake
    return scene.replace(ego=scene.ego.replace(s=jnp.float32(s0), l=jnp.float32(0.0), v=jnp.float32(10.0))), t_brake


def braking_action(t, t_brake):
    """Part 4's action (v_f m/s, l_f m) at time t (s)."""
    if t < t_brake:
        return 10.0, 0.0
    return (0.0, 0.8) if t < t_brake + 2.0 else (15.8, 0.8)


def measure_braking(offsets=BRAKE_OFFSETS, log=print) -> list:
    """Part 4's rows: every SUMO step on which the lone person of `braking_trial` starts at the
    road's edge (not held by the harness), the ego before the step, whether SUMO's person stepped
    onto the road, and whether the JAX rules (`actors.crossing_blocked` with `waiting`, and
    `actors.entry_blocked`) keep it waiting, with the release margin and without it."""
    from sumo_bridge import SumoEnv

    rows = []
    with SumoEnv("pedestrian_crossing", difficulty=5) as env:
        lay, t = env.layout, env.traci
        half, edge = 0.5 * lay.ego.length, lay.road.right_edge
        h = env.params.dynamics.step_seconds / env.params.dynamics.n_substeps
        for offset in offsets:
            scene, t_brake = braking_trial(env, offset)
            person = jax.tree.map(lambda x: x[:1], scene.peds)
            env.reset(seed=0, scene=scene)
            ego, prev = env._ego, None
            for k in range(16 * env.params.dynamics.n_substeps):
                before = ego
                ego = env.advance(ego, jnp.asarray(braking_action(k * h, t_brake), jnp.float32))
                if "ped0" not in t.person.getIDList():
                    continue
                l = t.person.getPosition("ped0")[1]
                if prev is not None and abs(prev - edge) < 0.02 and "ped0" not in env._held:
                    front, rear, v = before.s + half, before.s - half, before.v
                    kept_off = actors.entry_blocked(person, front, rear, lay)
                    waits = actors.crossing_blocked(person, front, rear, v, lay, waiting=jnp.ones(1, bool)) | kept_off
                    waits_without = actors.crossing_blocked(person, front, rear, v, lay) | kept_off
                    rows.append({"offset": offset, "k": k, "front": float(front), "rear": float(rear), "v": float(v),
                                 "went": bool(l > edge + 1e-3), "jax_waits": bool(waits[0]),
                                 "jax_waits_without_release_margin": bool(waits_without[0])})
                prev = l
        log(f"  part 4: {len(rows)} sub-steps at the edge in {len(offsets)} braking trials")
    return rows


def summarise_braking(rows: list) -> dict:
    """Part 4: how often the JAX rules wait or go as SUMO's person at the road's edge does."""
    went = np.array([r["went"] for r in rows], bool)
    out = {"sub_steps": len(rows)}
    for key in ("jax_waits", "jax_waits_without_release_margin"):
        waits = np.array([r[key] for r in rows], bool)
        out[key] = {"agree": float(np.mean(waits != went)) if rows else None,
                    "sumo_waits_jax_goes": int(np.sum(~went & ~waits)), "sumo_goes_jax_waits": int(np.sum(went & waits))}
    return out


def braking_table(summary: dict) -> str:
    lines = ["| JAX rules | sub-steps at the edge | agree with SUMO | SUMO waits, JAX goes | SUMO goes, JAX waits |",
             "|---|---|---|---|---|"]
    for key, name in (("jax_waits", "with the release margin"), ("jax_waits_without_release_margin", "without it")):
        s = summary[key]
        agree = "-" if s["agree"] is None else f"{100 * s['agree']:.1f}%"
        lines.append(f"| {name} | {summary['sub_steps']} | {agree} | {s['sumo_waits_jax_goes']} | {s['sumo_goes_jax_waits']} |")
    return "\n".join(lines)


def standing_table(rows: list) -> str:
    lines = ["| front (m) | SUMO: greatest l per trial (m) | JAX (m) |", "|---|---|---|"]
    for front in sorted({r["front"] for r in rows}):
        rs = [r for r in rows if r["front"] == front]
        sumo = " / ".join(f"{r['sumo_max_l']:.2f}" for r in rs)
        jax_l = " / ".join(f"{r['jax_max_l']:.2f}" for r in rs)
        lines.append(f"| {front:.2f} | {sumo} | {jax_l} |")
    return "\n".join(lines)


def summarise_vehicle(rows: list, lay) -> dict:
    """Per ego speed: where SUMO's persons on the ego lane stopped and were released, and how
    often the JAX person is within 0.3 m of SUMO's."""
    out = {}
    lane = (lay.road.right_edge, lay.road.right_edge + lay.road.lane_width)
    for v in SPEEDS:
        rs = [r for r in rows if r["v"] == v]
        stood = [r for r in rs if not r["moved"] and not r["held_by_harness"] and lane[0] < r["l"] < lane[1]]
        out[f"{v:g}"] = {"sub_steps": len(rs),
                         "stopped_front_min": min((r["front"] for r in stood), default=None),
                         "stood_rear_max": max((r["rear"] for r in stood), default=None),
                         "jax_within_0.3m": float(np.mean([abs(r["jax_l"] - r["sumo_l"]) < 0.3 for r in rs]))
                         if rs else None,
                         "jax_without_rule_within_0.3m": float(np.mean(
                             [abs(r["jax_l_without_rule"] - r["sumo_l"]) < 0.3 for r in rs])) if rs else None}
    return out


def vehicle_table(summary: dict) -> str:
    lines = ["| ego speed (m/s) | sub-steps | SUMO: least front at which a person stood (m) | "
             "greatest rear at which it stood (m) | JAX person within 0.3 m of SUMO's | the same without "
             "the crossing rule |", "|---" * 6 + "|"]
    for v, s in summary.items():
        f = (lambda x: "-" if x is None else f"{x:.2f}")
        pct = (lambda x: "-" if x is None else f"{100 * x:.1f}%")
        lines.append(f"| {v} | {s['sub_steps']} | {f(s['stopped_front_min'])} | {f(s['stood_rear_max'])} | "
                     f"{pct(s['jax_within_0.3m'])} | {pct(s['jax_without_rule_within_0.3m'])} |")
    return "\n".join(lines)


def _stats(values) -> dict:
    v = np.asarray([x for x in values if x is not None], np.float64)
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "mean": float(v.mean()), "sd": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "p05": float(np.percentile(v, 5)), "median": float(np.median(v)), "p95": float(np.percentile(v, 95))}


def summarise(rows: list) -> dict:
    out = {}
    groups = {"all": rows, "alone": [r for r in rows if r["others"] == 0],
              "with others": [r for r in rows if r["others"]],
              "held up": [r for r in rows if r.get("holdup")]}
    for g, rs in groups.items():
        stripes = [int(round(r["crossing_offset"] / STRIPE_WIDTH)) for r in rs if "crossing_offset" in r]
        foot = [int(round(r["footway_offset"] / STRIPE_WIDTH)) for r in rs if "footway_offset" in r]
        out[g] = {"persons": len(rs),
                  "crossing_offset": _stats(r.get("crossing_offset") for r in rs),
                  "crossing_stripes": {str(k): stripes.count(k) for k in sorted(set(stripes))},
                  "crossing_vs_jax": _stats(r.get("crossing_vs_jax") for r in rs),
                  "footway_offset": _stats(r.get("footway_offset") for r in rs),
                  "footway_stripes": {str(k): foot.count(k) for k in sorted(set(foot))},
                  "enter_gap": _stats(r.get("enter_gap") for r in rs),
                  # against the free walk: the JAX path without `footway_holdups` and `step_aside`
                  "enter_gap_free_walk": _stats(r.get("enter_gap_free_walk") for r in rs),
                  "leave_gap": _stats(r.get("leave_gap") for r in rs),
                  "cross_speed_ratio": _stats(r.get("cross_speed_ratio") for r in rs)}
    return out


def table(summary: dict) -> str:
    def f(s):
        return "-" if not s.get("n") else f"{s['mean']:+.3f} +- {s['sd']:.3f} [{s['p05']:+.2f}, {s['p95']:+.2f}]"

    lines = ["| group | persons | crossing offset (m) | crossing stripes | SUMO - JAX s on the crossing (m) | "
             "footway offset (m) | footway stripes | "
             "entry gap SUMO - JAX (s) | against the free walk (s) | exit gap (s) | speed across / sampled |",
             "|---" * 11 + "|"]
    for g, s in summary.items():
        lines.append(f"| {g} | {s['persons']} | {f(s['crossing_offset'])} | {s['crossing_stripes']} | "
                     f"{f(s['crossing_vs_jax'])} | "
                     f"{f(s['footway_offset'])} | {s['footway_stripes']} | {f(s['enter_gap'])} | "
                     f"{f(s['enter_gap_free_walk'])} | "
                     f"{f(s['leave_gap'])} | {f(s['cross_speed_ratio'])} |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=200, help="random crossing scenes (>= 1)")
    parser.add_argument("--trials", type=int, default=280, help="part 2's person-and-vehicle trials (>= 0)")
    parser.add_argument("--seed", type=int, default=0, help="the scenes' PRNG seed")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("benchmarks/results/pedestrians.json"))
    args = parser.parse_args(argv)
    if args.scenes < 1:
        parser.exit(2, f"error: --scenes must be >= 1, got {args.scenes}\n")
    if args.trials < 0:
        parser.exit(2, f"error: --trials must be >= 0, got {args.trials}\n")
    try:
        check_writable(args.out.parent)
    except ValueError as e:
        parser.exit(2, f"error: {e}\n")
    rows = measure(args.scenes, args.seed)
    summary = summarise(rows)
    print(table(summary))
    from jaxocc.sim.env import make

    vehicle = measure_vehicle(args.trials)
    vsummary = summarise_vehicle(vehicle, make("pedestrian_crossing").layout)
    print(vehicle_table(vsummary))
    standing = measure_standing()
    print(standing_table(standing))
    braking = measure_braking()
    bsummary = summarise_braking(braking)
    print(braking_table(bsummary))
    command = "python -m benchmarks.pedestrians " + " ".join(sys.argv[1:] if argv is None else argv)
    atomic_write(args.out, json.dumps({"command": command, "scenes": args.scenes, "seed": args.seed,
                                       "summary": summary, "vehicle_trials": args.trials,
                                       "vehicle_summary": vsummary, "standing": standing,
                                       "braking_summary": bsummary, "braking": braking, "persons": rows},
                                      indent=1))
    print(f"wrote {args.out}")
    return summary, vsummary


if __name__ == "__main__":
    main()
