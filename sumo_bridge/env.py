"""`SumoEnv`: a jaxocc scene run in real SUMO through libsumo, with the JAX env's observation,
action and reward.

    env = SumoEnv("pedestrian_crossing", difficulty=5)
    obs, info = env.reset(seed=0)                 # obs (32, 32, 4) float32, as jaxocc
    obs, reward, terminated, truncated, info = env.step(np.array([8.0, 0.0]))   # (v_f m/s, l_f m)
    env.close()

What comes from where:
- The episode's random scene (ego speed, pedestrians' spawn time, place and speed, the stopped
  car) is sampled by the JAX env's own `initial_state`, so both simulators draw from one
  distribution and a seed gives the same scene in both.
- The ego follows jaxocc's Frenet trajectory (`jaxocc.sim.dynamics.substep`) on every 0.1 s SUMO
  step: it is placed with `vehicle.moveToXY` (keepRoute=2) and has SUMO's speed and lane-change
  safety off (speed mode 0, lane-change mode 0), so nothing in SUMO stops it from colliding.
- Pedestrians are SUMO persons moved by SUMO's striping model. They depart at the sampled time
  and place on a footway behind the occluder, walk at the sampled speed, cross on the priority
  crossing, and wait beyond the far sidewalk (as the JAX pedestrians stop there).
- The OGM is ray-cast by the jaxocc ray caster (`Env.observe`) from the poses and sizes SUMO
  reports: persons, the parked occluder, the stopped car, the barrier polygon (its vertices'
  centroid and mean radius), and the ego itself.
- Collisions are jaxocc's footprint check (`jaxocc.sim.collision.collides`) on every SUMO step, the ground truth.
  SUMO's own collision report (`--collision.check-junctions`, action warn) is kept beside it in
  info["sumo_collision"].

The module is about 340 lines because it is one class that owns one libsumo session (start,
scene insertion, the step, reading poses back), whose parts share that session's state.

One SUMO runs per process (libsumo is a process-wide singleton): a second open SumoEnv in the
same process is refused. Parallel evaluation uses worker processes (`sumo_bridge.evaluation`).
"""
from __future__ import annotations

import math
import os
import pathlib
import warnings

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np

from jaxocc.sim import collision, dynamics, geometry, reward, road
from jaxocc.sim.actors import Pedestrians, Vehicle
from jaxocc.sim.dynamics import EgoState
from jaxocc.sim.env import make
from jaxocc.sim.ogm import GridParams
from jaxocc.sim.state import ego_box
from sumo_bridge import network
from sumo_bridge.binaries import binary, libsumo

WARMUP_STEPS = 3  # SUMO steps before the episode's t = 0: insert, park the occluder, place the ego
FOREVER = 1e7  # s: the duration of the parked and stopped vehicles' stops
EGO, OCCLUDER, STOPPED = "ego", "occluder", "stopped"
MAX_SEED = 2**31 - 1  # SUMO's --seed is a 32-bit signed int


class SumoError(RuntimeError):
    """SUMO failed or refused a command mid-episode (the episode cannot go on)."""


_OPEN = {"env": None}


def _box(space) -> gymnasium.spaces.Box:
    """A gymnax Box as a Gymnasium Box (float32)."""
    low = np.broadcast_to(np.asarray(space.low, np.float32), space.shape)
    high = np.broadcast_to(np.asarray(space.high, np.float32), space.shape)
    return gymnasium.spaces.Box(low, high, space.shape, np.float32)


def _yaw(angle_deg: float) -> float:
    """jaxocc yaw (rad) of a SUMO heading (degrees, 0 = north, clockwise)."""
    return math.radians(90.0 - angle_deg)


def check_seed(seed) -> int:
    """`seed` as an int, or ValueError unless it is an integer in [0, MAX_SEED] (SUMO's --seed
    and jax.random.PRNGKey both take it)."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be an int in [0, {MAX_SEED}] (2**31 - 1), got {seed!r}; the Gymnasium env "
                         "(sumo_bridge.gymnasium_env) draws one for reset(seed=None)")
    return int(seed)


class SumoEnv:
    """One jaxocc scene in SUMO. `scene`: "pedestrian_crossing" or "curved_road"; `layout`
    replaces the scene's SceneLayout (same name), e.g. with other gaps or pedestrian ranges."""

    def __init__(self, scene: str, difficulty: int = 5, grid: GridParams | None = None,
                 cache=None, sumo_binary: str | None = None, layout=None):
        self.jax_env = make(scene)
        extra = {} if layout is None else {"layout": layout}  # e.g. a scene found by jaxocc.evaluation.ablation
        self.params = self.jax_env.make_params(difficulty=difficulty, grid=grid, **extra)
        self.layout = self.params.layout
        self.network = network.build(self.layout, difficulty, cache)
        self.traci = libsumo()
        self.sumo_binary = sumo_binary or binary("sumo")
        dyn = self.params.dynamics
        self.step_length = dyn.step_seconds / dyn.n_substeps
        p = self.params
        self._initial = jax.jit(lambda key: self.jax_env.initial_state(key, p))
        self._observe = jax.jit(lambda state, first: self.jax_env.observe(state, p, first))
        self._collides = jax.jit(lambda state, ego: collision.collides(state, ego, 0.0, p))
        self._ego_box = jax.jit(lambda ego: ego_box(ego, p))
        self._gaps = jax.jit(lambda box, centres: geometry.box_circle_gap(box, centres, p.layout.pedestrians.radius))
        self._substep = jax.jit(lambda ego, a: dynamics.substep(ego, a, dyn))
        self._reward = jax.jit(lambda v, acc, l, c: reward.reward(v, acc, l, c, self.layout.road.speed_limit))
        self._started = False
        self._error_log = str(pathlib.Path(self.network.net_file).with_name(f"sumo-errors-{os.getpid()}.log"))
        self._state = None
        self._barrier = None
        self._closed = False
        self._ped_speed, self._held = np.zeros(0, np.float32), set()  # sampled speeds; persons held
        self._last = None  # (obs, info) of the last step, returned again by a step after the end

    # ------------------------------------------------------------------ lifecycle
    @property
    def observation_space(self) -> gymnasium.spaces.Box:
        """The JAX env's observation space, as a Gymnasium Box."""
        return _box(self.jax_env.observation_space(self.params))

    @property
    def action_space(self) -> gymnasium.spaces.Box:
        """(v_f m/s, l_f m): the JAX env's action space, as a Gymnasium Box."""
        return _box(self.jax_env.action_space(self.params))

    def _args(self, seed: int):
        return ["-n", self.network.net_file, "-a", self.network.additional_file,
                "--step-length", f"{self.step_length:g}", "--begin", "0",
                "--collision.check-junctions", "true", "--collision.action", "warn",
                "--pedestrian.model", "striping", "--pedestrian.striping.dawdling", "0", "--time-to-teleport", "-1", "--step-method.ballistic", "true",
                "--no-step-log", "true", "--no-warnings", "true", "--seed", str(seed),
                "--error-log", self._error_log]

    def _sumo_said(self) -> str:
        """The last lines SUMO wrote to its error log, for an error message."""
        try:
            lines = pathlib.Path(self._error_log).read_text().strip().splitlines()
        except OSError:
            return ""
        return (" SUMO said: " + " | ".join(lines[-3:])) if lines else ""

    def _load(self, seed: int) -> None:
        if _OPEN["env"] is not None and _OPEN["env"] is not self:
            raise RuntimeError("one SUMO instance runs per process and another SumoEnv is open here: "
                               "close it first, or evaluate in worker processes (sumo_bridge.evaluation)")
        try:
            if self._started:
                self.traci.load(self._args(seed))
            else:
                self.traci.start([self.sumo_binary] + self._args(seed))
                self._started = True
                _OPEN["env"] = self
        except Exception as e:  # libsumo raises its own FatalTraCIError / TraCIException
            self.close()
            raise SumoError(f"SUMO did not start on {self.network.net_file}: {e}.{self._sumo_said()}") from e

    def close(self) -> None:
        """Stop this env's SUMO (safe to call twice; `reset` starts it again)."""
        self._closed, self._state = True, None
        if self._started:
            try:
                self.traci.close()
            except Exception:
                pass
            self._started = False
        if _OPEN["env"] is self:
            _OPEN["env"] = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------ episode
    def sample_scene(self, seed: int = 0, key=None):
        """The JAX env's initial state for `seed` (or a PRNG `key`): the episode's random scene."""
        return self._initial(jax.random.PRNGKey(check_seed(seed)) if key is None else key)

    def reset(self, seed: int = 0, key=None, scene=None):
        """A new episode: (obs (size, size, 4) float32, info). The scene is sampled from `seed`
        (an int in [0, 2**31 - 1], also SUMO's seed; None is refused: the Gymnasium env draws
        seeds) or `key` by the JAX env, or given as a jaxocc EnvState (`scene`)."""
        scene = self.start_episode(seed, key, scene)
        self._ego = scene.ego
        obs, self._state = self._observe(self._sensed(scene), True)
        self._closed, self._last = False, None
        return np.asarray(obs), {"sumo_time": self.traci.simulation.getTime()}

    def start_episode(self, seed: int = 0, key=None, scene=None):
        """(Re)load SUMO and place the episode's actors, up to its t = 0; returns the jaxocc
        scene (EnvState). No observation is made (`reset` makes it)."""
        if scene is None:
            scene = self.sample_scene(seed, key)
        else:
            self.jax_env.check_state(scene, self.params)
        self._load(check_seed(seed))
        t = self.traci
        lay, net = self.layout, self.network
        try:
            t.route.add("ego_route", list(net.ego_edges))
            if net.occluder_space is not None:
                t.vehicle.add(OCCLUDER, "ego_route", typeID=OCCLUDER, depart="now", departPos="stop")
                t.vehicle.setParkingAreaStop(OCCLUDER, OCCLUDER, duration=FOREVER)
            if lay.stopped_vehicle is not None and bool(scene.vehicle.present):
                # The jam: it stands until its jam clears (SUMO time of the episode's t = 0 plus
                # clear_time, a whole number of steps: SUMO ends the stop at the first step at or
                # after `until`), then drives off along the route (its vType's accel and maxSpeed).
                pos = float(scene.vehicle.s0) + network.LEAD_IN + 0.5 * lay.stopped_vehicle.length
                t.vehicle.add(STOPPED, "ego_route", typeID=STOPPED, depart="now", departPos="stop",
                              departSpeed="0", departLane=str(net.ego_lane))
                t.vehicle.setStop(STOPPED, net.ego_edges[0], pos=pos, laneIndex=net.ego_lane,
                                  duration=0.0, until=(WARMUP_STEPS - 0.5) * self.step_length + float(scene.vehicle.clear_time))
            t.vehicle.add(EGO, "ego_route", typeID=EGO, depart="now",
                          departPos=f"{network.LEAD_IN + 0.5 * lay.ego.length:.3f}", departSpeed="0",
                          departLane=str(net.ego_lane))
            self._add_pedestrians(scene)
            t.simulationStep()
            t.vehicle.setSpeedMode(EGO, 0)
            t.vehicle.setLaneChangeMode(EGO, 0)
            t.simulationStep()
            self.move_ego(scene.ego)
            t.simulationStep()
            if EGO not in t.vehicle.getIDList():
                raise SumoError("SUMO did not insert the ego vehicle")
            if net.occluder_space is not None and not t.vehicle.isStoppedParking(OCCLUDER):
                raise SumoError("SUMO did not park the occluder in its space")
            self._barrier = self._read_barrier()
        except SumoError:
            raise
        except Exception as e:
            raise SumoError(f"SUMO failed while setting up the episode: {e}.{self._sumo_said()}") from e
        self._state = scene
        return scene

    def _add_pedestrians(self, scene) -> None:
        if self.layout.pedestrians is None:
            return
        fw = self.network.footway
        t = self.traci
        wp = np.asarray(scene.peds.waypoints)
        t0, speed = np.asarray(scene.peds.t0), np.asarray(scene.peds.speed)
        self._ped_speed, self._held = speed, set()
        exit_pos = max(0.1, fw["target_y"] - fw["exit_start_y"])
        for i in range(wp.shape[0]):
            pid = f"ped{i}"
            depart = WARMUP_STEPS * self.step_length + float(t0[i])
            # A spawn point beyond the footway's corner starts at its end, next to the crossing.
            pos = min(float(wp[i, 0, 0] - fw["start_x"]), fw["length"] - 0.1)
            t.person.add(pid, fw["edge"], pos, depart=depart, typeID="walker")
            t.person.appendWalkingStage(pid, [fw["edge"], fw["exit_edge"]], exit_pos, speed=float(speed[i]))
            t.person.appendWaitingStage(pid, FOREVER)

    def _read_barrier(self):
        if self.layout.barrier is None:
            return None
        ring = np.asarray(self.traci.polygon.getShape("barrier"), np.float64)
        if len(ring) > 1 and np.allclose(ring[0], ring[-1]):
            ring = ring[:-1]
        centre = ring.mean(axis=0)
        return centre.astype(np.float32), np.float32(np.linalg.norm(ring - centre, axis=1).mean())

    def _give_way(self, ego: EgoState) -> None:
        """The JAX pedestrians' rule (`jaxocc.sim.actors.walk`) in SUMO: hold a person (speed 0)
        whose next 0.1 s would bring it closer than wait_margin to the ego; release it (its own
        speed) otherwise. (On the crossing SUMO's striping model does the same by itself; this
        holds them on the sidewalk and walking area too.)"""
        rule, t = self.layout.pedestrians, self.traci
        if rule is None:
            return
        ids = t.person.getIDList()
        if not ids:
            return
        now = np.array([t.person.getPosition(pid) for pid in ids], np.float32)
        angle = np.radians([90.0 - t.person.getAngle(pid) for pid in ids])
        speed = np.array([self._ped_speed[int(pid[3:])] for pid in ids], np.float32)
        step = np.stack([np.cos(angle), np.sin(angle)], axis=1) * (speed * self.step_length)[:, None]
        box = self._ego_box(ego)
        gaps = np.asarray(self._gaps(box, jnp.asarray(np.concatenate([now, now + step]))))
        gap_now, gap_next = gaps[:len(ids)], gaps[len(ids):]
        waits = (gap_next < rule.wait_margin) & (gap_next < gap_now)
        for pid, hold, v in zip(ids, waits, speed):
            if hold != (pid in self._held):
                t.person.setSpeed(pid, 0.0 if hold else float(v))
                (self._held.add if hold else self._held.discard)(pid)

    def move_ego(self, ego: EgoState) -> None:
        """Place SUMO's ego at jaxocc pose `ego` (takes effect at the next SUMO step)."""
        lay = self.layout
        s, l, heading = float(ego.s), float(ego.l), float(ego.heading)
        if lay.road.curved:  # road.frenet_to_world, in plain floats (this runs on every SUMO step)
            r, lane_yaw = lay.road.curve_radius - l, s / lay.road.curve_radius
            x, y = r * math.sin(lane_yaw), lay.road.curve_radius - r * math.cos(lane_yaw)
        else:
            x, y, lane_yaw = s, l, 0.0
        yaw, half = lane_yaw + heading, 0.5 * lay.ego.length
        self.traci.vehicle.moveToXY(EGO, "", -1, x + half * math.cos(yaw), y + half * math.sin(yaw),
                                    angle=network.sumo_angle(yaw), keepRoute=2)

    def _vehicle_box(self, vid: str) -> np.ndarray:
        v = self.traci.vehicle
        (fx, fy), yaw = v.getPosition(vid), _yaw(v.getAngle(vid))
        half_len, half_w = 0.5 * v.getLength(vid), 0.5 * v.getWidth(vid)
        return np.array([fx - half_len * math.cos(yaw), fy - half_len * math.sin(yaw), yaw, half_len, half_w],
                        np.float32)

    def sensed_ego(self, v) -> EgoState:
        """The ego as SUMO reports it (Frenet pose from its position and angle), at speed v."""
        x, y, yaw = (float(c) for c in self._vehicle_box(EGO)[:3])
        lay = self.layout
        if lay.road.curved:  # road.world_to_frenet, in plain floats
            radius = lay.road.curve_radius
            angle = math.atan2(x, radius - y)
            s = radius * (angle + 2 * math.pi if angle < -0.5 else angle)
            l, heading = radius - math.hypot(x, y - radius), yaw - s / radius
        else:
            s, l, heading = x, y, yaw
        heading = (heading + math.pi) % (2 * math.pi) - math.pi
        f32 = np.float32
        return EgoState(s=f32(s), l=f32(l), v=np.asarray(v, np.float32), heading=f32(heading))

    def _sensed(self, state):
        """`state` with every actor's pose replaced by what SUMO reports now."""
        lay, t = self.layout, self.traci
        n = 0 if lay.pedestrians is None else lay.pedestrians.count
        centres, present = np.zeros((n, 2), np.float32), np.zeros((n,), bool)
        for pid in t.person.getIDList():
            i = int(pid[3:])
            centres[i], present[i] = t.person.getPosition(pid), True
        wp = np.repeat(centres[:, None], 3, axis=1)
        peds = Pedestrians(waypoints=wp, t0=np.where(present, 0.0, FOREVER).astype(np.float32),
                           speed=np.zeros((n,), np.float32), walked=np.zeros((n,), np.float32))
        boxes, box_on = np.array(state.boxes, np.float32), np.array(state.box_on, bool)
        k = 0
        if lay.occluder is not None:
            boxes[k], box_on[k] = self._vehicle_box(OCCLUDER), True
            k += 1
        vehicle = state.vehicle
        if lay.stopped_vehicle is not None:  # where SUMO has the jam car now, standing there
            on = STOPPED in t.vehicle.getIDList()
            s0 = vehicle.s0
            if on:
                x, y, yaw = (float(v) for v in self._vehicle_box(STOPPED)[:3])
                s0 = np.float32(road.world_to_frenet(x, y, yaw, lay)[0])
            vehicle = Vehicle(s0=s0, clear_time=np.float32(FOREVER), present=np.asarray(on))
        out = state.replace(ego=self.sensed_ego(state.ego.v), peds=peds, boxes=boxes, box_on=box_on,
                            vehicle=vehicle, t=np.zeros((), np.int32))
        if self._barrier is not None:
            out = out.replace(barrier_centre=self._barrier[0], barrier_radius=self._barrier[1])
        return out

    def _sumo_collision(self) -> bool:
        return any(EGO in (c.collider, c.victim) for c in self.traci.simulation.getCollisions())

    def advance(self, ego, action):
        """One SUMO step (a sub-step of `step`): the ego (a jaxocc EgoState) driven one sub-step
        towards `action` (clipped, (2,)), placed in SUMO, persons in its way held by the 0.5 m rule,
        then SUMO's own step; returns the ego after it. `step` is n_substeps of these with the
        collision checks; benchmarks.pedestrians drives SUMO by it alone."""
        ego = self._substep(ego, action)
        self.move_ego(ego)
        self._give_way(ego)
        self.traci.simulationStep()
        return ego

    def step(self, action):
        """Advance one step (1 s = n_substeps SUMO steps) under action (v_f m/s, l_f m).

        Returns (obs, reward, terminated, truncated, info), as the JAX env's `step_env` (info has
        the same keys, plus "sumo_collision"). A non-finite action raises ValueError. A step after
        the episode ended is a no-op, as in the JAX env: the ended scene observed again (its
        previous-OGM frame now the current one), reward 0,
        terminated / truncated repeated, info["episode_over"] set (and a warning: call reset()).
        """
        if self._closed:
            raise RuntimeError("this SumoEnv is closed: call reset() to start SUMO and a new episode")
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        action = np.asarray(action, np.float32).reshape(-1)
        if action.shape != (2,) or not np.all(np.isfinite(action)):
            raise ValueError(f"the action must be 2 finite numbers (v_f m/s, l_f m), got {action!r}")
        if bool(self._state.terminated) or bool(self._state.truncated):
            warnings.warn("SumoEnv.step after the episode ended is a no-op; call reset() for a new episode",
                          stacklevel=2)
            obs, info = self._last
            obs = obs.copy()
            obs[..., 1] = obs[..., 0]  # the ended scene observed again, as the JAX env does
            info = dict(info, collision=False, success=False, sumo_collision=False, episode_over=True)
            return obs, 0.0, bool(self._state.terminated), bool(self._state.truncated), info
        dyn, lay = self.params.dynamics, self.layout
        action = jnp.asarray(dynamics.clip_action(jnp.asarray(action), dyn))
        prev, ego = self._state, self._ego
        collision = sumo_collision = False
        try:
            for _ in range(dyn.n_substeps):
                ego = self.advance(ego, action)
                sensed = self._sensed(prev.replace(ego=ego))
                sumo_collision |= self._sumo_collision()
                if bool(self._collides(sensed, sensed.ego)):
                    collision = True
                    break
        except Exception as e:
            raise SumoError(f"SUMO failed mid-episode: {e}.{self._sumo_said()}") from e
        accel = (float(ego.v) - float(prev.ego.v)) / dyn.step_seconds
        # As in the JAX env: only a collision is terminal; the road's end is a truncation.
        success = float(ego.s) >= lay.road.length and not collision
        terminated = collision
        t = int(prev.t) + 1
        truncated = (t >= int(self.params.max_steps) or success) and not terminated
        r = float(self._reward(ego.v, accel, ego.l, collision))
        self._ego = ego
        obs, state = self._observe(sensed, False)
        self._state = state.replace(t=jnp.asarray(t, jnp.int32), ego=ego, accel=jnp.asarray(accel, jnp.float32),
                                    terminated=jnp.asarray(terminated), truncated=jnp.asarray(truncated))
        info = {"speed": float(ego.v), "accel": accel, "lateral_offset": float(ego.l), "progress": float(ego.s),
                "collision": collision, "success": success, "terminated": terminated, "truncated": truncated,
                "difficulty": int(prev.difficulty), "invalid_action": False, "episode_over": False,
                "sumo_collision": sumo_collision, "sumo_time": self.traci.simulation.getTime()}
        self._last = (np.asarray(obs), info)
        return np.asarray(obs), r, terminated, truncated, info
