"""The SUMO network of a scene, built by netconvert from plain XML generated from its `SceneLayout`.

One source of truth: every length comes from the jaxocc layout, and the difficulty-dependent
placements (the occluder, the barrier) from the same `jaxocc.sim.actors` functions the JAX simulator
uses. Coordinates are jaxocc's world frame (netconvert's offset normalisation is off), so a SUMO
position is a jaxocc position.

- Straight road (pedestrian crossing): two one-way edges per direction, split at the crosswalk
  node C. The ego direction has a sidewalk lane (index 0) and the ego lane; the oncoming direction
  a sidewalk and `lanes_left` lanes. The crossing is a SUMO <crossing> at C, `crosswalk_width`
  wide. A footway (pedestrian-only edge) runs behind the occluder at the centre of the spawn band
  and joins C, and an exit footway leaves C beyond the far sidewalk: persons walk footway ->
  crossing -> exit footway. The occluder's parking space is in the additional file.
- Curved road: one edge whose shape is the arc of the ego lane's centre line (1 m segments). The
  barrier is a filled polygon (a 256-gon on the barrier's circle) in the additional file.

Both roads start `LEAD_IN` m before s = 0 and end `RUN_OUT` m after the end of the road, so that
lane position = s + LEAD_IN on the ego lane.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import pathlib
import subprocess
import tempfile

import numpy as np
import sumolib

from jaxocc.files import atomic_write
from jaxocc.sim import actors
from jaxocc.sim.scenes import N_DIFFICULTIES, SceneLayout
from sumo_bridge.binaries import binary

LEAD_IN = 30.0  # m of road before the ego's start
RUN_OUT = actors.RUN_OUT  # m of road after road_length (the jam car leaves at its end, as in JAX)
BARRIER_VERTICES = 256
ARC_STEP = 1.0  # m between the points of the curved edge's shape
EGO_EDGES_STRAIGHT = ("WC", "CE")
EGO_EDGES_CURVED = ("R",)
BUILDER_VERSION = 2  # part of the cache key: bump when the files built from the same XML change


class NetworkBuildError(RuntimeError):
    """netconvert failed, or the scene cannot be expressed as a SUMO network."""


@dataclasses.dataclass(frozen=True)
class Network:
    """A built scene: the files SUMO loads and the numbers the bridge needs to place actors."""

    net_file: str
    additional_file: str
    scene: str
    difficulty: int
    ego_edges: tuple  # the ego's route
    ego_lane: int  # the ego lane's index on each of ego_edges
    occluder_space: tuple | None  # (x, y, angle_deg) of the occluder's front bumper, SUMO angle
    footway: dict | None  # {"edge", "start_x", "centre_y", "width", "length", "exit_edge", "target_y",
    #                        "exit_start_y"}: the persons' footway behind the occluder and exit


def sumo_angle(yaw) -> float:
    """SUMO's heading (degrees, 0 = north, clockwise) of a jaxocc yaw (rad, 0 = +x, anticlockwise)."""
    return (90.0 - math.degrees(float(yaw))) % 360.0


def _fmt(points) -> str:
    return " ".join(f"{x:.3f},{y:.3f}" for x, y in points)


def _lanes(sidewalk: float, width: float, n: int) -> str:
    lanes = []
    if sidewalk > 0:
        lanes.append(f'<lane index="0" allow="pedestrian" width="{sidewalk:g}"/>')
    first = len(lanes)
    lanes += [f'<lane index="{first + i}" disallow="pedestrian" width="{width:g}"/>' for i in range(n)]
    return "".join(lanes)


def _straight(lay: SceneLayout, difficulty: int):
    """Plain XML (nodes, edges, connections) and the placements of the pedestrian-crossing road."""
    yb = lay.road.right_edge + lay.road.lane_width  # the ego lane's left border: where both directions meet
    x0, x1 = -LEAD_IN, lay.road.length + RUN_OUT
    side = lay.road.sidewalk_width
    n_ego, n_on = 1 + (side > 0), lay.road.lanes_left + (side > 0)
    nodes = [("W", x0, yb), ("E", x1, yb)]
    pairs = [("W", "E")]
    footway = None
    extra_edges, connections = [], []
    if lay.crosswalk is not None:
        cs = lay.crosswalk.s
        nodes.append(("C", cs, yb))
        pairs = [("W", "C"), ("C", "E")]
        connections.append(f'<crossing node="C" edges="WC CW" priority="true" width="{lay.crosswalk.width:g}"/>')
        # The footway behind the occluder, the JAX pedestrians' (actors.sample_pedestrians), as
        # wide as the spawn band.
        centre_y = float(actors.footway_centre(lay, difficulty))
        d_lo, d_hi = lay.pedestrians.spawn_depth_range
        width = (d_hi - d_lo) + 2 * lay.pedestrians.radius
        start_x = lay.occluder.end_s - lay.occluder.length - 5.0
        exit_y = lay.road.left_edge + side + lay.pedestrians.far_margin + 10.0
        nodes += [("P", start_x, centre_y), ("N", cs, exit_y)]
        c = actors.FOOTWAY_CORNER  # the JAX pedestrians turn where the footway does
        shape = [(start_x, centre_y), (cs - c, centre_y), (cs, centre_y + c), (cs, yb)]
        extra_edges += [
            f'<edge id="PC" from="P" to="C" numLanes="1" speed="3" allow="pedestrian" '
            f'width="{width:g}" spreadType="center" shape="{_fmt(shape)}"/>',
            '<edge id="CN" from="C" to="N" numLanes="1" speed="3" allow="pedestrian" width="2" '
            'spreadType="center"/>',
        ]
        footway = {"edge": "PC", "start_x": start_x, "centre_y": centre_y, "width": width,
                   "exit_edge": "CN", "target_y": lay.road.left_edge + lay.pedestrians.far_margin}
    edges = []
    for a, b in pairs:
        for frm, to, n in ((a, b, n_ego), (b, a, n_on)):
            edges.append(f'<edge id="{frm}{to}" from="{frm}" to="{to}" numLanes="{n}" '
                         f'speed="{lay.road.speed_limit:g}" spreadType="right">'
                         f'{_lanes(side, lay.road.lane_width, n - (side > 0))}</edge>')
    occluder_space = None
    if lay.occluder is not None:
        x, y, yaw, half_len, _ = (float(v) for v in actors.occluder_box(lay, difficulty))
        occluder_space = (x + half_len * math.cos(yaw), y + half_len * math.sin(yaw), sumo_angle(yaw))
    node_xml = "".join(f'<node id="{i}" x="{x:.3f}" y="{y:.3f}" type="priority"/>' for i, x, y in nodes)
    return node_xml, "".join(edges + extra_edges), "".join(connections), footway, occluder_space


def _curved(lay: SceneLayout):
    if lay.road.lanes_left or lay.road.sidewalk_width or lay.crosswalk is not None or lay.occluder is not None:
        raise NetworkBuildError("the SUMO builder supports a curved road of one lane with no sidewalk, "
                                "crosswalk or occluder")
    radius = lay.road.curve_radius
    s = np.arange(-LEAD_IN, lay.road.length + RUN_OUT + 1e-9, ARC_STEP)
    xy = [(radius * math.sin(v / radius), radius - radius * math.cos(v / radius)) for v in s]
    nodes = f'<node id="A" x="{xy[0][0]:.3f}" y="{xy[0][1]:.3f}"/><node id="B" x="{xy[-1][0]:.3f}" y="{xy[-1][1]:.3f}"/>'
    edge = (f'<edge id="R" from="A" to="B" numLanes="1" speed="{lay.road.speed_limit:g}" spreadType="center" '
            f'width="{lay.road.lane_width:g}" shape="{_fmt(xy)}"/>')
    return nodes, edge, "", None, None


def _additional(lay: SceneLayout, difficulty: int, occluder_space, ego_edge: str, ego_lane: int,
                lane_length: float | None = None) -> str:
    """The additional file: vehicle types, the occluder's parking area (on the ego lane, which must
    hold it: `lane_length` once the network is built) and the barrier polygon."""
    parts = [
        f'<vType id="ego" vClass="passenger" length="{lay.ego.length:g}" width="{lay.ego.width:g}" minGap="0"/>',
    ]
    if lay.stopped_vehicle is not None:
        sv = lay.stopped_vehicle  # it drives off as the JAX jam car does: accel up to cruise_speed
        parts.append(f'<vType id="stopped" vClass="passenger" length="{sv.length:g}" width="{sv.width:g}" '
                     f'minGap="0" accel="{sv.accel:g}" decel="4.5" sigma="0" maxSpeed="{sv.cruise_speed:g}" '
                     'speedFactor="1" speedDev="0"/>')
    if lay.occluder is not None:
        parts.append(f'<vType id="occluder" vClass="delivery" length="{lay.occluder.length:g}" '
                     f'width="{lay.occluder.width:g}" minGap="0"/>')
    if lay.pedestrians is not None:
        # Persons walk at the sampled speed (no deviation) and cross whatever comes; they give way
        # to a standing ego through TraCI (SumoEnv._give_way), as the JAX pedestrians do.
        parts.append(f'<vType id="walker" vClass="pedestrian" length="{2 * lay.pedestrians.radius:g}" '
                     f'width="{2 * lay.pedestrians.radius:g}" speedDev="0" impatience="1" jmIgnoreFoeProb="1" '
                     'jmIgnoreFoeSpeed="100"/>')
    if occluder_space is not None:
        x, y, angle = occluder_space
        end = x - 1 + LEAD_IN if lane_length is None else min(x - 1 + LEAD_IN, lane_length - 0.5)
        parts.append(
            f'<parkingArea id="occluder" lane="{ego_edge}_{ego_lane}" startPos="{max(0.0, end - 19):.2f}" '
            f'endPos="{end:.2f}" roadsideCapacity="0"><space x="{x:.3f}" y="{y:.3f}" '
            f'angle="{angle:.3f}" width="{lay.occluder.width:g}" length="{lay.occluder.length:g}"/></parkingArea>')
    if lay.barrier is not None:
        centre, radius = actors.barrier_circle(lay, difficulty)
        (cx, cy), radius = np.asarray(centre, np.float64), float(radius)
        angles = np.arange(BARRIER_VERTICES) * 2 * math.pi / BARRIER_VERTICES
        ring = [(cx + radius * math.cos(a), cy + radius * math.sin(a)) for a in angles]
        parts.append(f'<poly id="barrier" type="barrier" color="0.6,0.4,0.2" fill="1" layer="1" '
                     f'shape="{_fmt(ring + ring[:1])}"/>')
    return "<additional>" + "".join(parts) + "</additional>\n"


def default_cache() -> pathlib.Path:
    """Where built networks are kept: $JAXOCC_SUMO_CACHE, else a folder in the temp dir."""
    return pathlib.Path(os.environ.get("JAXOCC_SUMO_CACHE", pathlib.Path(tempfile.gettempdir()) / "jaxocc-sumo"))


def build(layout: SceneLayout, difficulty: int, cache=None) -> Network:
    """The network of `layout` at `difficulty` (1..5), built by netconvert or taken from the cache.

    The cache key is a hash of the generated XML and BUILDER_VERSION, so a changed layout is rebuilt. Files are
    written atomically, so parallel workers may build the same network at once.
    """
    if not isinstance(difficulty, (int, np.integer)) or not 1 <= difficulty <= N_DIFFICULTIES:
        raise ValueError(f"difficulty must be an int in 1..{N_DIFFICULTIES}, got {difficulty!r}")
    difficulty = int(difficulty)
    if layout.road.curved:
        nodes, edges, cons, footway, occluder_space = _curved(layout)
        ego_edges, ego_lane = EGO_EDGES_CURVED, 0
    else:
        nodes, edges, cons, footway, occluder_space = _straight(layout, difficulty)
        ego_edges = EGO_EDGES_STRAIGHT if layout.crosswalk is not None else ("WE",)
        ego_lane = 1 if layout.road.sidewalk_width > 0 else 0
    files = {
        "nodes.nod.xml": f"<nodes>{nodes}</nodes>\n",
        "edges.edg.xml": f"<edges>{edges}</edges>\n",
        "connections.con.xml": f"<connections>{cons}</connections>\n",
        "scene.add.xml": _additional(layout, difficulty, occluder_space, ego_edges[0], ego_lane),
    }
    key = hashlib.sha1(json.dumps([BUILDER_VERSION, files], sort_keys=True).encode()).hexdigest()[:16]
    folder = pathlib.Path(cache or default_cache()) / f"{layout.name}-d{difficulty}-{key}"
    net_file, meta_file = folder / "scene.net.xml", folder / "network.json"
    if not meta_file.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        for name, text in files.items():
            atomic_write(folder / name, text)
        tmp = folder / f"scene.net.xml.{os.getpid()}.tmp"
        cmd = [binary("netconvert"), "--node-files", str(folder / "nodes.nod.xml"),
               "--edge-files", str(folder / "edges.edg.xml"),
               "--connection-files", str(folder / "connections.con.xml"),
               "--output-file", str(tmp), "--offset.disable-normalization", "true",
               "--no-turnarounds", "true", "--crossings.guess", "false", "--no-warnings", "true"]
        if footway is not None:
            cmd += ["--walkingareas", "true"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0 or not tmp.is_file():
            raise NetworkBuildError(f"netconvert failed for {layout.name} (difficulty {difficulty}):\n"
                                    f"{done.stdout}{done.stderr}")
        os.replace(tmp, net_file)
        net = _read(net_file)
        if occluder_space is not None:  # the junction's size decides how long the ego lane is
            length = net.getLane(f"{ego_edges[0]}_{ego_lane}").getLength()
            atomic_write(folder / "scene.add.xml",
                          _additional(layout, difficulty, occluder_space, ego_edges[0], ego_lane, length))
        if footway is not None:
            footway = dict(footway, exit_start_y=net.getLane(footway["exit_edge"] + "_0").getShape()[0][1],
                           length=net.getLane(footway["edge"] + "_0").getLength())
        atomic_write(meta_file, json.dumps({"footway": footway, "occluder_space": occluder_space}))
    meta = json.loads(meta_file.read_text())
    return Network(net_file=str(net_file), additional_file=str(folder / "scene.add.xml"), scene=layout.name,
                   difficulty=difficulty, ego_edges=tuple(ego_edges), ego_lane=ego_lane,
                   occluder_space=tuple(meta["occluder_space"]) if meta["occluder_space"] else None,
                   footway=meta["footway"])


def _read(net_file):
    return sumolib.net.readNet(str(net_file))
