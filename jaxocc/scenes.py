"""Scene layouts: the single definition of each scene's geometry.

A `SceneLayout` holds plain numbers (metres, seconds, m/s) and nothing JAX-specific, so the SUMO
harness can rebuild the same scene from it. The JAX simulator carries it inside `EnvParams`, where
its float fields are pytree leaves (so a curriculum or a gradient can change them without a
recompile) and its structural fields (counts, flags, the name) are static.

World frame: the ego lane's centre line starts at the origin heading +x. The Frenet frame of that
lane is s (m, along the centre line) and l (m, to the left). A curved road turns left with constant
radius, its centre of curvature at (0, curve_radius).
"""
from __future__ import annotations

from typing import Tuple

from flax import struct

Range = Tuple[float, float]
PerDifficulty = Tuple[float, float, float, float, float]

N_DIFFICULTIES = 5


@struct.dataclass
class SceneLayout:
    """Geometry and actor distributions of one scene. Lengths in m, times in s, speeds in m/s."""

    # --- structure (static: changing these recompiles) ---
    name: str = struct.field(pytree_node=False)
    curved: bool = struct.field(pytree_node=False)  # False: straight road along +x
    lanes_left: int = struct.field(pytree_node=False)  # lanes left of the ego lane (oncoming)
    has_crosswalk: bool = struct.field(pytree_node=False)
    has_occluder: bool = struct.field(pytree_node=False)
    has_barrier: bool = struct.field(pytree_node=False)
    n_pedestrians: int = struct.field(pytree_node=False)
    has_stopped_vehicle: bool = struct.field(pytree_node=False)

    # --- road ---
    road_length: float  # reaching s >= road_length ends the episode (success)
    lane_width: float
    sidewalk_width: float  # on both sides of the carriageway; 0 = none
    speed_limit: float  # v_lim of the reward
    curve_radius: float  # radius of the ego lane's centre line (only used when curved)

    # --- ego ---
    ego_length: float
    ego_width: float
    ego_speed0_range: Range  # initial speed ~ U(range)

    # --- crosswalk and occluder (pedestrian crossing) ---
    crosswalk_s: float  # s of the crosswalk's centre line
    crosswalk_width: float
    occluder_length: float
    occluder_width: float
    occluder_end_s: float  # s of the occluder's end nearest the crosswalk
    occluder_gap: PerDifficulty  # gap from the right road edge to the occluder, per difficulty

    # --- pedestrians ---
    ped_radius: float
    ped_speed_range: Range
    ped_spawn_time_range: Range  # each pedestrian appears at t0 ~ U(range)
    ped_spawn_depth_range: Range  # how far behind the occluder's far side it appears
    ped_far_margin: float  # how far beyond the far road edge it walks

    # --- barrier and stopped vehicle (curved road) ---
    barrier_gap: PerDifficulty  # gap from the inner road edge to the barrier, per difficulty
    stopped_vehicle_prob: float
    stopped_vehicle_s_range: Range
    vehicle_length: float
    vehicle_width: float

    @property
    def right_edge(self) -> float:
        """l of the carriageway's right edge (m)."""
        return -0.5 * self.lane_width

    @property
    def left_edge(self) -> float:
        """l of the carriageway's left edge (m)."""
        return (0.5 + self.lanes_left) * self.lane_width


_COMMON = dict(
    lane_width=3.5,
    ego_length=4.5,
    ego_width=1.8,
    ped_radius=0.3,
    vehicle_length=4.5,
    vehicle_width=1.8,
)

PEDESTRIAN_CROSSING = SceneLayout(
    name="pedestrian_crossing",
    curved=False,
    lanes_left=1,
    has_crosswalk=True,
    has_occluder=True,
    has_barrier=False,
    n_pedestrians=4,
    has_stopped_vehicle=False,
    road_length=120.0,
    sidewalk_width=2.5,
    speed_limit=10.0,
    curve_radius=0.0,
    ego_speed0_range=(5.0, 10.0),
    crosswalk_s=75.0,
    crosswalk_width=4.0,
    occluder_length=8.0,
    occluder_width=2.5,
    occluder_end_s=72.5,
    occluder_gap=(4.0, 3.0, 2.0, 1.0, 0.3),
    ped_speed_range=(1.0, 2.0),
    ped_spawn_time_range=(0.0, 8.0),
    ped_spawn_depth_range=(0.5, 3.0),
    ped_far_margin=3.0,
    barrier_gap=(0.0, 0.0, 0.0, 0.0, 0.0),
    stopped_vehicle_prob=0.0,
    stopped_vehicle_s_range=(0.0, 0.0),
    **_COMMON,
)

CURVED_ROAD = SceneLayout(
    name="curved_road",
    curved=True,
    lanes_left=0,
    has_crosswalk=False,
    has_occluder=False,
    has_barrier=True,
    n_pedestrians=0,
    has_stopped_vehicle=True,
    road_length=150.0,
    sidewalk_width=0.0,
    speed_limit=15.0,
    curve_radius=60.0,
    ego_speed0_range=(7.5, 15.0),
    crosswalk_s=0.0,
    crosswalk_width=0.0,
    occluder_length=0.0,
    occluder_width=0.0,
    occluder_end_s=0.0,
    occluder_gap=(0.0, 0.0, 0.0, 0.0, 0.0),
    ped_speed_range=(0.0, 0.0),
    ped_spawn_time_range=(0.0, 0.0),
    ped_spawn_depth_range=(0.0, 0.0),
    ped_far_margin=0.0,
    barrier_gap=(6.0, 4.5, 3.0, 1.5, 0.5),
    stopped_vehicle_prob=0.5,
    stopped_vehicle_s_range=(40.0, 135.0),
    **_COMMON,
)

SCENES = {layout.name: layout for layout in (PEDESTRIAN_CROSSING, CURVED_ROAD)}


def get_layout(name: str) -> SceneLayout:
    """The layout of scene `name`; raises ValueError listing the valid names."""
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}; valid scenes: {', '.join(sorted(SCENES))}")
    return SCENES[name]
