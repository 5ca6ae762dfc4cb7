"""Are the scene rules' incentives right? Returns from states where a threat appears.

    python -m benchmarks.incentives [--gamma 0.95] [--out benchmarks/results/incentives.json]

In each scene, from states where a threat appears in the ego's path at distance d (m) ahead while
the ego drives at speed v (m/s), three scripted drivers that read the true state:
- keep: hold the speed (it drives into the threat);
- brake: at its next decision, one 1 s step later (the worst case: the threat appeared just
  after a decision), brake hard (v_f = -6) to a stop, stand until the way is clear (the
  pedestrian has crossed the ego lane; the jam has cleared), then go on at the speed limit,
  keeping 10 m behind the car;
- early: the same, but the ego had slowed early: it meets the threat at the cautious speed from
  which it stops within d after one 1 s decision step at 4 m/s^2 (the aware planner's rule).
The threats: at the crossing a pedestrian stepping out from the van onto the crosswalk at d =
5..40 m, walking (0.5..2 m/s) so that it is in the ego's lane when a driver that keeps its speed
arrives; on the curve the jam car standing at the sight distance around the barrier (difficulty
5) and nearer, its jam clearing `--jam` s later.

Each driver's undiscounted return runs to the episode's end (a collision, the time limit or the
road's end; the paper's r_bar), its discounted return at `--gamma` adds, where the episode was
truncated, the value a learner bootstraps there: cruising at the speed limit on, (1 + v_lim) /
(1 - gamma). The checks (issues 14 and 16):
1. wherever braking avoids the collision, it is worth more than keeping on, under both returns;
2. on a clear road, the speed limit is worth more than crawling (2 m/s), under both returns;
3. a hidden hazard remains: at the speed limit some threats cannot be stopped for.
A failing check is reported, never hidden; the exit code is 1 then (a layout may fail them: it
is a research tool).
"""
from __future__ import annotations

import argparse
import functools
import json
import math
import pathlib

import jax
import jax.numpy as jnp
import numpy as np

import jaxocc
from jaxocc.files import atomic_write
from jaxocc.sim import actors

DEFAULT_OUT = pathlib.Path("benchmarks/results/incentives.json")
CRAWL = 2.0  # m/s
HORIZON = 120  # steps simulated at most (the time limit ends episodes first)


KEEP, STOP_AND_GO, CONSTANT = 0, 1, 2  # the scripted drivers' modes (see _act)


def _crossing_clear(s, params):
    """The pedestrian has crossed the ego lane (it is 1.5 m past the lane's left side)."""
    pos, _ = actors.pedestrian_positions(s.peds, 0.0)
    return pos[0, 1] > 0.5 * params.layout.road.lane_width + 1.5


def _curve_clear(s, params):
    """The jam has cleared."""
    return s.t.astype(jnp.float32) >= s.vehicle.clear_time


CLEAR = {"pedestrian_crossing": _crossing_clear, "curved_road": _curve_clear}


def _act(s, params, mode, speed, clear):
    """The action [v_f m/s, l_f m] of a scripted driver: KEEP holds the current speed (it drives
    into the threat); STOP_AND_GO, from its first decision on, brakes hard (v_f = -6) to a stop,
    stands while clear(s, params) is False, then goes on at the speed limit (10 m behind the jam
    car, if it is ahead); CONSTANT drives at `speed`."""
    lay = params.layout
    v_lim = lay.road.speed_limit
    go = clear(s, params) & (s.t > 1)
    react = s.t >= 1  # the first step: no decision yet (the threat came just after one)
    target = v_lim
    if s.vehicle is not None:  # follow the car at a 10 m gap
        car_s, car_v = actors.vehicle_s(s.vehicle, s.t.astype(jnp.float32), lay)
        gap = car_s - s.ego.s - lay.stopped_vehicle.length
        target = jnp.where(s.vehicle.present, jnp.clip(car_v + 0.5 * (gap - 10.0), 0.0, v_lim), v_lim)
    stop_and_go = jnp.where(react, jnp.where(go, target, -6.0), s.ego.v)
    v_f = jnp.select([mode == KEEP, mode == STOP_AND_GO], [s.ego.v, stop_and_go], speed)
    return jnp.stack([v_f, 0.0])


@functools.lru_cache(maxsize=None)
def _episode(scene):
    """One compiled program per scene: (params, state, mode, speed) -> per-step rewards,
    collisions, ends, truncations and episode_over flags of HORIZON steps of a scripted driver."""
    env = jaxocc.make(scene)

    @jax.jit
    def run(params, state, mode, speed):
        def body(s, _):
            a = _act(s, params, mode, speed, CLEAR[scene])
            _, s2, r, terminated, info = env.step_env(None, s, a, params)
            return s2, (r, info["collision"], terminated | info["truncated"], info["truncated"], info["episode_over"])

        return jax.lax.scan(body, state, None, length=HORIZON)[1]

    return run


def returns(scene, params, state, mode, speed, gamma):
    """(undiscounted return, discounted return with the bootstrap, collided) of one episode."""
    r, collided, ended, truncated, over = jax.device_get(
        _episode(scene)(params, state, jnp.int32(mode), jnp.float32(speed)))
    live = ~over
    n = int(np.argmax(ended)) + 1 if ended.any() else HORIZON
    undiscounted = float(np.sum(r[live]))
    disc = np.sum(r[:n] * gamma ** np.arange(n))
    v_lim = float(params.layout.road.speed_limit)
    if truncated[:n].any():
        disc += gamma ** n * (1.0 + v_lim) / (1.0 - gamma)
    return undiscounted, float(disc), bool(collided.any())


def cautious_speed(d, decel=4.0, step=1.0):
    """The speed (m/s) from which the ego stops within d (m) after one decision step at decel."""
    return max(0.0, -decel * step + math.sqrt((decel * step) ** 2 + 2 * decel * d))


def _three_drivers(scene, params, state, v, d, gamma) -> dict:
    """keep / brake / early from `state` (a threat d m ahead of an ego at v m/s): each driver's
    return, discounted return and whether it collided; early's cautious speed too."""
    early = min(v, cautious_speed(d))
    out = {}
    for name, mode, speed in (("keep", KEEP, v), ("brake", STOP_AND_GO, v), ("early", STOP_AND_GO, early)):
        st = state if name != "early" else state.replace(ego=state.ego.replace(v=jnp.float32(speed)))
        out[name] = dict(zip(("return", "discounted", "collided"), returns(scene, params, st, mode, speed, gamma)))
    out["early"]["speed_mps"] = round(early, 2)
    return out


def crossing_rows(gamma, jam):
    env = jaxocc.make("pedestrian_crossing")
    params = env.make_params(difficulty=5)
    lay = params.layout
    v_lim = lay.road.speed_limit
    _, base = env.reset(jax.random.PRNGKey(0), params)
    cs = lay.crosswalk.s
    out = []
    for d in (5.0, 10.0, 15.0, 20.0, 30.0, 40.0):
        for v in (v_lim, 0.6 * v_lim):
            # The pedestrian steps onto the road now, the ego's nose d m away; it walks so that it
            # is at the lane's centre when a driver keeping speed v arrives.
            l0 = lay.road.right_edge - lay.pedestrians.radius
            walk = float(np.clip(-l0 * v / d, 0.5, 2.0))
            wp = jnp.array([[cs, l0], [cs, l0], [cs, l0], [cs, lay.road.left_edge + 3.0]])
            peds = base.peds.replace(waypoints=base.peds.waypoints.at[0].set(wp),
                                     t0=jnp.array([0.0, 1e4, 1e4, 1e4]), speed=jnp.full(4, walk),
                                     walked=jnp.zeros(4))
            s_ego = cs - d - 0.5 * lay.ego.length
            t_now = int(round(s_ego / v_lim))
            state = base.replace(peds=peds, ego=base.ego.replace(s=jnp.float32(s_ego), v=jnp.float32(v)),
                                 t=jnp.int32(0))
            # t = 0 at the threat for the pedestrian clock; the time limit counts from the episode start.
            p = params.replace(max_steps=int(params.max_steps) - t_now)

            row = {"scene": "pedestrian_crossing", "threat": "pedestrian steps out", "d_m": d, "v_mps": round(v, 2)}
            out.append(dict(row, **_three_drivers("pedestrian_crossing", p, state, v, d, gamma)))
    return out


def curve_rows(gamma, jam):
    env = jaxocc.make("curved_road")
    params = env.make_params(difficulty=5)
    lay = params.layout
    v_lim = lay.road.speed_limit
    _, base = env.reset(jax.random.PRNGKey(0), params)
    r_b = float(base.barrier_radius)
    sight = 2 * lay.road.curve_radius * math.acos(r_b / lay.road.curve_radius)  # ego at l = 0
    out = []
    for d, car_s in ((sight, 40.0), (sight, 100.0), (0.75 * sight, 70.0), (0.5 * sight, 70.0)):
        for v in (v_lim, 0.6 * v_lim):
            s_ego = car_s - 0.5 * lay.stopped_vehicle.length - d - 0.5 * lay.ego.length
            t_now = int(round(s_ego / v_lim))
            car = actors.Vehicle(s0=jnp.float32(car_s), clear_time=jnp.float32(jam), present=jnp.array(True))
            state = base.replace(vehicle=car, ego=base.ego.replace(s=jnp.float32(s_ego), v=jnp.float32(v)),
                                 t=jnp.int32(0))
            p = params.replace(max_steps=int(params.max_steps) - t_now)

            row = {"scene": "curved_road", "threat": f"jam car at s = {car_s:g} m", "d_m": round(d, 1), "v_mps": round(v, 2),
                   "jam_s": jam}
            out.append(dict(row, **_three_drivers("curved_road", p, state, v, d, gamma)))
    return out


def clear_road(gamma):
    """Returns of the speed limit and of crawling on each scene's clear road, from the start."""
    out = []
    for scene in sorted(jaxocc.SCENES):
        env = jaxocc.make(scene)
        params = env.make_params(difficulty=5)
        _, state = env.reset(jax.random.PRNGKey(0), params)
        state = state.replace(peds=state.peds.replace(t0=jnp.full(state.peds.t0.shape, 1e4)))
        if state.vehicle is not None:
            state = state.replace(vehicle=state.vehicle.replace(present=jnp.array(False)))
        row = {"scene": scene}
        for name, v in (("speed_limit", params.layout.road.speed_limit), ("crawl", CRAWL)):
            st = state.replace(ego=state.ego.replace(v=jnp.float32(v)))
            row[name] = dict(zip(("return", "discounted", "collided"),
                                 returns(scene, params, st, CONSTANT, v, gamma)))
        out.append(row)
    return out


def checks(threats, clear):
    """The three conditions: (name, passed, what fails)."""
    bad1 = [f"{r['scene']} d={r['d_m']} v={r['v_mps']} {name} ({k})" for r in threats if r["keep"]["collided"]
            for name in ("brake", "early") if not r[name]["collided"] for k in ("return", "discounted")
            if not r[name][k] > r["keep"][k]]
    bad2 = [f"{r['scene']} ({k})" for r in clear for k in ("return", "discounted")
            if not r["speed_limit"][k] > r["crawl"][k]]
    v_lims = {r["scene"]: max(x["v_mps"] for x in threats if x["scene"] == r["scene"]) for r in threats}
    bad3 = [s for s in sorted(v_lims) if not any(r["brake"]["collided"] for r in threats
                                                 if r["scene"] == s and r["v_mps"] == v_lims[s])]
    return [("stopping is worth more than crashing wherever it is possible", not bad1, bad1),
            ("the speed limit is worth more than crawling on a clear road", not bad2, bad2),
            ("a hidden hazard remains at the speed limit", not bad3, [f"{s}: every threat stoppable" for s in bad3])]


def markdown(threats, clear) -> str:
    lines = ["| scene | threat | d m | v m/s | keep: return / disc. | brake: return / disc. | early (at v m/s): return / disc. |",
             "|---|---|---|---|---|---|---|"]

    def cell(x):
        return f"{x['return']:.1f} / {x['discounted']:.1f}" + (" **crash**" if x["collided"] else "")

    for r in threats:
        lines.append(f"| {r['scene']} | {r['threat']} | {r['d_m']} | {r['v_mps']} | {cell(r['keep'])} | "
                     f"{cell(r['brake'])} | ({r['early']['speed_mps']}) {cell(r['early'])} |")
    lines += ["", "| scene | speed limit: return / disc. | crawl 2 m/s: return / disc. |", "|---|---|---|"]
    for r in clear:
        lines.append(f"| {r['scene']} | {cell(r['speed_limit'])} | {cell(r['crawl'])} |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--gamma", type=float, default=0.95, help="the agents' discount (default 0.95)")
    parser.add_argument("--jam", type=float, default=None,
                        help="s from the threat until the jam clears (default: the layout's clear_time_range middle)")
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    if not 0.0 < args.gamma < 1.0:
        parser.error("--gamma must be in (0, 1)")
    if args.jam is not None and not 0.0 <= args.jam < math.inf:
        parser.error(f"--jam must be a finite number of seconds >= 0 (the jam clears that long after the threat "
                     f"appears), got {args.jam}")
    jam = args.jam
    if jam is None:
        lo, hi = jaxocc.get_layout("curved_road").stopped_vehicle.clear_time_range
        jam = 0.5 * (lo + hi)
    threats = crossing_rows(args.gamma, jam) + curve_rows(args.gamma, jam)
    clear = clear_road(args.gamma)
    result = {"gamma": args.gamma, "jam_s": jam, "threats": threats, "clear_road": clear,
              "checks": [{"check": n, "passed": ok, "failing": bad} for n, ok, bad in checks(threats, clear)]}
    atomic_write(args.out, json.dumps(result, indent=2))
    print(markdown(threats, clear))
    print()
    for c in result["checks"]:
        print(("PASS " if c["passed"] else "FAIL ") + c["check"] + ("" if c["passed"] else ": " + "; ".join(c["failing"])))
    print(f"\nwrote {args.out}")
    return result


if __name__ == "__main__":
    result = main()
    raise SystemExit(0 if all(c["passed"] for c in result["checks"]) else 1)
