"""Draw a scene (road, actors, occlusion shadow, ego) and the 4 observation channels to a PNG."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, PathPatch, Polygon  # noqa: E402
from matplotlib.path import Path  # noqa: E402

from jaxocc.sim import actors, geometry, ogm, road  # noqa: E402
from jaxocc.sim import observation  # noqa: E402
from jaxocc.sim.env import Env  # noqa: E402
from jaxocc.sim.state import EnvParams, EnvState, ego_box, obstacles  # noqa: E402

CHANNELS = ("OGM now", "OGM previous step", "road raster", "speed plane")


def _band(layout, l_lo, l_hi, s_lo, s_hi, n=80):
    """Polygon (k, 2) of the Frenet band s in [s_lo, s_hi], l in [l_lo, l_hi]."""
    s = np.linspace(s_lo, s_hi, n)
    x0, y0, _ = road.frenet_to_world(s, np.full(n, l_lo), layout)
    x1, y1, _ = road.frenet_to_world(s[::-1], np.full(n, l_hi), layout)
    return np.concatenate([np.stack([x0, y0], -1), np.stack([x1, y1], -1)])


def draw_scene(ax, env: Env, state: EnvState, params: EnvParams, window: float = 40.0):
    """Draw the world around the ego on matplotlib axes `ax`."""
    lay = params.layout
    ego = np.asarray(ego_box(state.ego, params))
    centre = ego[:2] + 0.5 * window * np.array([np.cos(ego[2]), np.sin(ego[2])])
    ax.set_facecolor("#dfe8d0")
    s_lo, s_hi = -20.0, float(lay.road.length) + 20.0
    walk = float(lay.road.sidewalk_width)
    if walk > 0:
        for lo, hi in ((lay.road.right_edge - walk, lay.road.right_edge), (lay.road.left_edge, lay.road.left_edge + walk)):
            ax.add_patch(Polygon(_band(lay, lo, hi, s_lo, s_hi), color="#c8c8c8", zorder=1))
    ax.add_patch(Polygon(_band(lay, lay.road.right_edge, lay.road.left_edge, s_lo, s_hi), color="#6f6f6f", zorder=1))
    for k in range(1, lay.road.lanes_left + 1):
        ax.plot(*_band(lay, lay.road.right_edge + k * lay.road.lane_width, lay.road.right_edge + k * lay.road.lane_width, s_lo, s_hi)[:80].T,
                color="white", ls="--", lw=1, zorder=2)
    if lay.crosswalk is not None:
        half = 0.5 * lay.crosswalk.width
        ax.add_patch(Polygon(_band(lay, lay.road.right_edge, lay.road.left_edge, lay.crosswalk.s - half, lay.crosswalk.s + half),
                             facecolor="none", edgecolor="white", hatch="||", lw=0, zorder=2))
    end = _band(lay, lay.road.right_edge, lay.road.left_edge, lay.road.length, lay.road.length, n=2)
    ax.plot(end[:, 0], end[:, 1], color="gold", lw=2, zorder=2)
    if lay.barrier is not None:
        ax.add_patch(Circle(np.asarray(state.barrier_centre), float(state.barrier_radius), color="#8b5a2b", zorder=3))
    t = float(state.t) * float(params.dynamics.step_seconds)
    world = obstacles(state, t, params)  # the static boxes and the jam car at t
    for box, on in zip(np.asarray(world.boxes), np.asarray(world.box_on)):
        if on:
            ax.add_patch(Polygon(np.asarray(geometry.box_corners(box)), color="#3b5b92", zorder=3))
    pos, present = actors.pedestrian_positions(state.peds, t)
    for p, on in zip(np.asarray(pos), np.asarray(present)):
        if on:
            ax.add_patch(Circle(p, float(lay.pedestrians.radius) * 1.5, color="#d62728", zorder=4))
    ax.add_patch(Polygon(np.asarray(geometry.box_corners(ego)), color="#2ca02c", zorder=4))

    # Occlusion shadow: the window minus the visibility polygon of the LIDAR beams.
    dist = np.minimum(np.asarray(observation.scan(state, params)), float(params.grid.max_range))
    dirs = np.asarray(ogm.beam_directions(params.grid.n_beams))
    c, s = np.cos(ego[2]), np.sin(ego[2])
    local = dirs * dist[:, None]
    vis = ego[:2] + np.stack([c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1]], -1)
    w = window
    outer = centre + np.array([[-w, -w], [w, -w], [w, w], [-w, w], [-w, -w]])
    verts = np.concatenate([outer, vis[::-1], vis[-1:]])
    codes = ([Path.MOVETO] + [Path.LINETO] * 3 + [Path.CLOSEPOLY]
             + [Path.MOVETO] + [Path.LINETO] * (len(vis) - 1) + [Path.CLOSEPOLY])
    ax.add_patch(PathPatch(Path(verts, codes), facecolor="black", alpha=0.35, lw=0, zorder=5))
    ax.set_xlim(centre[0] - w, centre[0] + w)
    ax.set_ylim(centre[1] - w, centre[1] + w)
    ax.set_aspect("equal")
    ax.set_title(f"{lay.name}, difficulty {int(state.difficulty)}, t = {t:.0f} s, v = {float(state.ego.v):.1f} m/s")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_observation(axes, obs):
    """Draw the 4 channels of obs (size, size, 4) on 4 axes."""
    obs = np.asarray(obs)
    for c, ax in enumerate(axes):
        ax.imshow(obs[..., c], cmap="gray_r" if c < 2 else "viridis", vmin=0.0, vmax=1.0, interpolation="nearest")
        ax.set_title(CHANNELS[c], fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])


def render(path, env: Env, state: EnvState, obs, params: EnvParams) -> str:
    """Write a PNG of the scene and its observation to `path`; return the path."""
    fig = plt.figure(figsize=(12, 6))
    grid = fig.add_gridspec(2, 4, width_ratios=[2, 2, 1, 1])
    draw_scene(fig.add_subplot(grid[:, :2]), env, state, params)
    axes = [fig.add_subplot(grid[i // 2, 2 + i % 2]) for i in range(4)]
    draw_observation(axes, obs)
    fig.text(0.52, 0.02, "OGM: white free, grey unknown, black occupied; top = ahead", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return str(path)
