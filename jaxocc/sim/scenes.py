"""Scene layouts: the single definition of each scene's geometry, as nested optional parts.

A `SceneLayout` holds plain numbers (metres, seconds, m/s) and nothing JAX-specific, so the SUMO
harness rebuilds the same scene from it. It is the road and the ego, plus the parts a scene has:
a crosswalk, an occluder, pedestrians, a barrier, a stopped vehicle; a part a scene lacks is None
(so `layout.barrier is None` is how code asks "has this scene a barrier?"). The JAX simulator
carries the layout inside `EnvParams`, where its float fields are pytree leaves (a curriculum or
a gradient can change them without a recompile) and its structure (which parts exist, counts,
the name) is static.

World frame: the ego lane's centre line starts at the origin heading +x. The Frenet frame of that
lane is s (m, along the centre line) and l (m, to the left). A curved road turns left with constant
radius, its centre of curvature at (0, curve_radius).
"""
from __future__ import annotations

from typing import Optional, Tuple

from flax import struct

from jaxocc.checks import NON_NEGATIVE, NON_NEGATIVE_INT, POSITIVE, POSITIVE_INT, PROBABILITY, Pair, check, check_fields

Range = Tuple[float, float]
PerDifficulty = Tuple[float, float, float, float, float]

N_DIFFICULTIES = 5


@struct.dataclass
class Road:
    """The carriageway. A straight road runs along +x; a curved one (curve_radius set) turns left."""

    length: float  # reaching s >= length ends the episode
    lane_width: float
    sidewalk_width: float  # on both sides of the carriageway; 0 = none
    speed_limit: float  # v_lim of the reward (m/s)
    lanes_left: int = struct.field(pytree_node=False, default=0)  # lanes left of the ego lane (oncoming)
    curve_radius: Optional[float] = None  # radius of the ego lane's centre line; None: straight

    @property
    def curved(self) -> bool:
        return self.curve_radius is not None

    @property
    def right_edge(self) -> float:
        """l of the carriageway's right edge (m)."""
        return -0.5 * self.lane_width

    @property
    def left_edge(self) -> float:
        """l of the carriageway's left edge (m)."""
        return (0.5 + self.lanes_left) * self.lane_width


@struct.dataclass
class Ego:
    length: float
    width: float
    speed0_range: Range  # initial speed ~ U(range), m/s


@struct.dataclass
class Crosswalk:
    s: float  # s of the crosswalk's centre line
    width: float


@struct.dataclass
class Occluder:
    """A parked vehicle right of the road, ending at `end_s`."""

    length: float
    width: float
    end_s: float  # s of the occluder's end nearest the crosswalk
    gap: PerDifficulty  # gap from the right road edge to the occluder, per difficulty


@struct.dataclass
class Pedestrians:
    """How pedestrians are spawned (behind the occluder, then across the crosswalk), and how they
    give way: a pedestrian does not step to within `wait_margin` of a vehicle in its way (standing
    or moving, as SUMO's persons on a crossing); it waits where it is until the way is clear. A
    vehicle that arrives while it is in its path hits it."""

    count: int = struct.field(pytree_node=False)
    radius: float
    speed_range: Range
    spawn_time_range: Range  # each pedestrian appears at t0 ~ U(range)
    spawn_depth_range: Range  # how far behind the occluder's far side it appears
    far_margin: float  # how far beyond the far road edge it walks
    wait_margin: float = 0.5  # m: how close a pedestrian walks up to a vehicle in its way


@struct.dataclass
class Barrier:
    """A solid disc inside the curve."""

    gap: PerDifficulty  # gap from the inner road edge to the barrier, per difficulty


@struct.dataclass
class StoppedVehicle:
    """A car standing in the ego lane in some episodes (a traffic jam), until the jam clears at
    a random time; then it drives off along the lane, accelerating to a cruising speed."""

    prob: float  # probability that it is there in an episode
    s_range: Range  # its centre's s ~ U(range)
    length: float
    width: float
    clear_time_range: Range = (10.0, 20.0)  # s from the episode's start: the jam clears at ~ U(range)
    accel: float = 2.0  # m/s^2 as it drives off
    cruise_speed: float = 10.0  # m/s it accelerates to


@struct.dataclass
class SceneLayout:
    """Geometry and actor distributions of one scene. Lengths in m, times in s, speeds in m/s."""

    name: str = struct.field(pytree_node=False)
    road: Road
    ego: Ego
    time_limit: int = struct.field(pytree_node=False, default=30)  # steps: EnvParams.max_steps' default
    crosswalk: Optional[Crosswalk] = None
    occluder: Optional[Occluder] = None
    pedestrians: Optional[Pedestrians] = None
    barrier: Optional[Barrier] = None
    stopped_vehicle: Optional[StoppedVehicle] = None

    def validate(self) -> "SceneLayout":
        """Raise ValueError on a number out of its range (naming it; traced values pass) or on
        parts that do not fit together; return self."""
        check("layout.time_limit", self.time_limit, POSITIVE_INT)
        if self.road.curve_radius is not None:
            check("layout.road.curve_radius", self.road.curve_radius, POSITIVE)
        for part, ranges in _RANGES.items():
            if getattr(self, part) is not None:
                check_fields(getattr(self, part), ranges, f"layout.{part}.")
        if self.crosswalk is not None and self.road.curved:
            raise ValueError("a crosswalk is only supported on a straight road")
        if self.pedestrians is not None and (self.crosswalk is None or self.occluder is None):
            raise ValueError("pedestrians need a crosswalk to cross and an occluder to appear behind")
        if self.barrier is not None and not self.road.curved:
            raise ValueError("a barrier is only supported inside a curved road")
        return self


# The range of each number of a layout's parts (a per-difficulty tuple: of each entry).
_RANGES = {
    "road": dict(length=POSITIVE, lane_width=POSITIVE, sidewalk_width=NON_NEGATIVE, speed_limit=POSITIVE,
                 lanes_left=NON_NEGATIVE_INT),
    "ego": dict(length=POSITIVE, width=POSITIVE, speed0_range=Pair(NON_NEGATIVE)),
    "crosswalk": dict(s=NON_NEGATIVE, width=POSITIVE),
    "occluder": dict(length=POSITIVE, width=POSITIVE, end_s=NON_NEGATIVE, gap=NON_NEGATIVE),
    "pedestrians": dict(count=POSITIVE_INT, radius=POSITIVE, speed_range=Pair(NON_NEGATIVE),
                        spawn_time_range=Pair(NON_NEGATIVE), spawn_depth_range=Pair(NON_NEGATIVE),
                        far_margin=NON_NEGATIVE, wait_margin=NON_NEGATIVE),
    "barrier": dict(gap=NON_NEGATIVE),
    "stopped_vehicle": dict(prob=PROBABILITY, s_range=Pair(NON_NEGATIVE), length=POSITIVE, width=POSITIVE,
                            clear_time_range=Pair(NON_NEGATIVE), accel=POSITIVE, cruise_speed=POSITIVE),
}

EGO = Ego(length=4.5, width=1.8, speed0_range=(0.5, 1.0))  # speed0_range is replaced per scene

PEDESTRIAN_CROSSING = SceneLayout(
    name="pedestrian_crossing",
    # 300 m of road: at the speed limit the 30 s time limit, not the road's end, ends an episode.
    road=Road(length=300.0, lane_width=3.5, sidewalk_width=2.5, speed_limit=10.0, lanes_left=1),
    ego=EGO.replace(speed0_range=(5.0, 10.0)),
    crosswalk=Crosswalk(s=75.0, width=4.0),
    # The van ends 3.5 m before the crosswalk, 1 m from the road at difficulty 5: a careful
    # driver that creeps and looks sees a pedestrian step out in time (the aware planner: 1.6%
    # collisions, python -m jaxocc.evaluate --policy aware --scenario pedestrian_crossing), where
    # at 0.3 m and 0.5 m before the crosswalk nobody could.
    occluder=Occluder(length=8.0, width=2.5, end_s=69.5, gap=(4.0, 3.0, 2.0, 1.5, 1.0)),
    pedestrians=Pedestrians(count=4, radius=0.3, speed_range=(1.0, 2.0), spawn_time_range=(0.0, 8.0),
                            spawn_depth_range=(0.5, 3.0), far_margin=3.0),
)

CURVED_ROAD = SceneLayout(
    name="curved_road",
    # A 300 m arc of radius 60 m (286 degrees; with SUMO's 30 m lead-in and run-out it stays
    # within one turn), 40 s: room to stop behind the jam and drive on. The speed limit, 17 m/s,
    # is where a hidden hazard remains at difficulty 5: the sight distance around the barrier
    # (33 m at l = 0) is shorter than a stop from 17 m/s after one 1 s decision step (35 m); the
    # grid (42 m ahead) still sees past a stop from it at 4 m/s^2 (36 m + 2.25 m to the front).
    road=Road(length=300.0, lane_width=3.5, sidewalk_width=0.0, speed_limit=17.0, curve_radius=60.0),
    ego=EGO.replace(speed0_range=(8.5, 17.0)),
    time_limit=40,
    barrier=Barrier(gap=(6.0, 4.5, 3.0, 1.5, 0.5)),
    # The jam stands in the first third of the road and clears 4-10 s into the episode.
    stopped_vehicle=StoppedVehicle(prob=0.5, s_range=(40.0, 100.0), length=4.5, width=1.8,
                                   clear_time_range=(4.0, 10.0), accel=2.0, cruise_speed=17.0),
)

SCENES = {layout.name: layout for layout in (PEDESTRIAN_CROSSING, CURVED_ROAD)}


def get_layout(name: str) -> SceneLayout:
    """The layout of scene `name`; raises ValueError listing the valid names."""
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}; valid scenes: {', '.join(sorted(SCENES))}")
    return SCENES[name]
