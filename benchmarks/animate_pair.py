"""Where do the JAX and SUMO drives of one episode part? The pair side by side, as a GIF.

    python -m benchmarks.animate_pair --policy aware --episode 7 [--episode 9 ...]
        [--scene pedestrian_crossing] [--scene-seed 0] [--difficulty 5] [--out out/pairs]
    python -m benchmarks.animate_pair --mismatches benchmarks/results/sumo-planners/sumo_gap.json
        --name aware --first 3

Each episode is the one `benchmarks.eval_sumo` runs as episode K of --scene-seed (the JAX env's
scene from `episode_key`, SUMO's seed from `sumo_seed`): the policy drives it in the real
SumoEnv and in the JAX env, and every 1 s step is a frame with, for each simulator, the world
around the ego (`jaxocc.sim.render.draw_scene`: the road, the van, the ego, the pedestrians, the
occlusion shadow) and the OGM's occupancy channel. `--mismatches` takes the first --first
episodes whose outcomes differ from a `benchmarks.sumo_gap` JSON (of policy --name). Writes
OUT/NAME-episodeK.gif (matplotlib's pillow writer, 2 frames/s).
"""
from __future__ import annotations

import argparse
import json
import pathlib

import jax
import numpy as np

STEP_FPS = 2


def run_pair(policy: str, scene: str, difficulty: int, seed: int, episode: int):
    """([(state, obs)] per step in JAX, the same in SUMO, their outcomes), the initial one first."""
    from jaxocc.sim.env import make
    from sumo_bridge import SumoEnv
    from sumo_bridge.evaluation import episode_key, load_policy, sumo_seed

    env = make(scene)
    params = env.make_params(difficulty=difficulty)
    act = load_policy(policy, env, params)
    key = episode_key(seed, episode)
    observe = jax.jit(lambda s, first: env.observe(s, params, first))
    step = jax.jit(lambda s, a: env.step_env(jax.random.PRNGKey(0), s, a, params))
    obs, state = observe(env.initial_state(key, params), True)
    jax_frames, jax_collided = [(state, obs)], False
    for _ in range(int(params.max_steps)):
        obs, state, _, done, info = step(state, act(obs))
        jax_frames.append((state, obs))
        if bool(done):
            jax_collided = bool(info["collision"])
            break
    sumo_frames, sumo_collided = [], False
    with SumoEnv(scene, difficulty=difficulty) as senv:
        obs, _ = senv.reset(seed=sumo_seed(seed, episode), key=key)
        sumo_frames.append((senv._state, obs))
        for _ in range(int(params.max_steps)):
            obs, _, terminated, truncated, info = senv.step(np.asarray(act(obs)))
            sumo_frames.append((senv._state, obs))
            if terminated or truncated:
                sumo_collided = bool(info["collision"])
                break
    return env, params, jax_frames, sumo_frames, (jax_collided, sumo_collided)


def animate(path, policy: str, scene: str, difficulty: int, seed: int, episode: int) -> str:
    """Write the GIF of one paired episode to `path`; return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    from jaxocc.sim.render import draw_scene

    env, params, jax_frames, sumo_frames, (jc, sc) = run_pair(policy, scene, difficulty, seed, episode)
    n = max(len(jax_frames), len(sumo_frames))
    fig, axes = plt.subplots(2, 2, figsize=(10, 8), gridspec_kw={"width_ratios": [2, 1]})

    def frame(k):
        for row, (label, frames, collided) in enumerate((("JAX", jax_frames, jc), ("SUMO", sumo_frames, sc))):
            state, obs = frames[min(k, len(frames) - 1)]
            world, ogm = axes[row]
            world.clear()
            ogm.clear()
            draw_scene(world, env, state, params, window=25.0)
            end = " (ended: collision)" if collided and k >= len(frames) - 1 else (
                " (ended)" if k >= len(frames) - 1 else "")
            world.set_title(f"{label}: t = {min(k, len(frames) - 1)} s, v = {float(state.ego.v):.1f} m/s{end}",
                            fontsize=9)
            ogm.imshow(np.asarray(obs)[..., 0], cmap="gray_r", vmin=0.0, vmax=1.0, interpolation="nearest")
            ogm.set_title(f"{label} OGM (occupancy; top = ahead)", fontsize=9)
            ogm.set_xticks([])
            ogm.set_yticks([])
        fig.suptitle(f"{policy}, {scene}, scene seed {seed}, episode {episode}: collision in JAX {jc}, "
                     f"in SUMO {sc}", fontsize=10)

    anim = FuncAnimation(fig, frame, frames=n)
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(path), writer=PillowWriter(fps=STEP_FPS), dpi=60)
    plt.close(fig)
    return str(path)


def mismatched(gap_json, name: str, first: int) -> list:
    """(policy, scene, difficulty, scene seed, episode) of the first `first` episodes of policy
    `name` whose outcomes differ, from a benchmarks.sumo_gap JSON."""
    groups = json.loads(pathlib.Path(gap_json).read_text())["groups"]
    out = []
    for g in groups:
        if g["name"] != name or "skipped" in g:
            continue
        out += [(g["policy"], g["scene"], g["difficulty"], g["scene_seed"], d["episode"]) for d in g["mismatches"]]
    return out[:first]


def main(argv=None):
    from jaxocc.sim.scenes import SCENES

    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default=None, help="a planner name or a policy file (with --episode)")
    parser.add_argument("--episode", type=int, action="append", default=[], help="an episode index (repeatable)")
    parser.add_argument("--scene", default="pedestrian_crossing", help=f"of: {', '.join(SCENES)}")
    parser.add_argument("--scene-seed", type=int, default=0)
    parser.add_argument("--difficulty", type=int, default=5)
    parser.add_argument("--mismatches", type=pathlib.Path, default=None, help="a benchmarks.sumo_gap JSON")
    parser.add_argument("--name", default=None, help="with --mismatches: the policy's name there")
    parser.add_argument("--first", type=int, default=3, help="with --mismatches: how many episodes (>= 1)")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/pairs"))
    args = parser.parse_args(argv)
    if args.scene not in SCENES:
        parser.exit(2, f"error: unknown scene {args.scene!r}; valid scenes: {', '.join(SCENES)}\n")
    if args.mismatches is not None:
        if args.name is None or args.first < 1:
            parser.exit(2, "error: --mismatches needs --name NAME and --first >= 1\n")
        if not args.mismatches.is_file():
            parser.exit(2, f"error: no sumo_gap JSON at {args.mismatches}: run python -m benchmarks.sumo_gap first\n")
        todo = mismatched(args.mismatches, args.name, args.first)
        label = args.name
        if not todo:
            parser.exit(2, f"error: no mismatched episodes of {args.name!r} in {args.mismatches}\n")
    else:
        if args.policy is None or not args.episode:
            parser.exit(2, "error: give --policy and --episode K, or --mismatches with --name\n")
        if min(args.episode) < 0:
            parser.exit(2, f"error: --episode must be >= 0, got {min(args.episode)}\n")
        todo = [(args.policy, args.scene, args.difficulty, args.scene_seed, k) for k in args.episode]
        label = pathlib.Path(args.policy).stem
    paths = []
    for policy, scene, difficulty, seed, episode in todo:
        path = animate(args.out / f"{label}-episode{episode}.gif", policy, scene, difficulty, seed, episode)
        print(f"wrote {path}")
        paths.append(path)
    return paths


if __name__ == "__main__":
    main()
