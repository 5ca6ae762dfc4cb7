"""How did the runs train and how do they drive? Training curves (Figure 4), a behaviour plot (5).

    python -m benchmarks.figures [--checkpoints DIR] [--out DIR] [--episodes-steps 3000]

- OUT/training_curves.png: for each scene, the mean training return, collision rate and speed
  against env steps of every finished run, DIR/SCENE/AGENT/seedK/metrics.jsonl (each agent's
  mean over its seeds, with a band from the lowest to the highest seed where there are several),
  smoothed over 5 chunks (of 4k env steps);
- OUT/behaviour.png: ego positions (s along the road, lateral offset l) at every step of many
  episodes at difficulty 5, coloured by speed, for the planners and training seed 0 of each
  shipped agent (rows) in both scenes (columns).
"""
from __future__ import annotations

import argparse
import pathlib

import jax
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from jaxocc.agents.policies import PolicyFileError, policy_for  # noqa: E402
from jaxocc.evaluation import evaluate  # noqa: E402
from jaxocc.evaluation.table import AGENTS, PLANNERS, policy_path, shipped_seeds  # noqa: E402
from jaxocc.files import check_writable  # noqa: E402
from jaxocc.sim.env import make  # noqa: E402
from jaxocc.sim.scenes import SCENES  # noqa: E402
from jaxocc.training import read_metrics  # noqa: E402

DEFAULT_CHECKPOINTS = pathlib.Path("checkpoints")
DEFAULT_OUT = pathlib.Path("benchmarks/results")
CURVES = (("mean_return", "mean return"), ("collision_rate", "collision rate"), ("mean_speed", "speed (m/s)"))


def read_runs(checkpoints: pathlib.Path, scene: str) -> dict:
    """agent -> {training seed: (env_steps (n,), {metric: (n,)})} from the metrics.jsonl of each
    finished run DIR/SCENE/AGENT/seedK (one that exported its policy)."""
    runs = {}
    for agent in AGENTS:
        by_seed = {}
        for seed in shipped_seeds(checkpoints, scene, agent):
            path = policy_path(checkpoints, scene, agent, seed).parent / "metrics.jsonl"
            if not path.exists():
                continue
            rows = read_metrics(path.parent)
            by_seed[seed] = (np.array([r["env_steps"] for r in rows]),
                             {k: np.array([np.nan if r[k] is None else r[k] for r in rows], float) for k, _ in CURVES})
        if by_seed:
            runs[agent] = by_seed
    return runs


def smooth(x, window=5):
    kernel = np.ones(window) / window
    padded = np.concatenate([np.full(window - 1, x[0]), x])
    return np.convolve(np.nan_to_num(padded, nan=np.nanmean(x) if np.isfinite(x).any() else 0.0),
                       kernel, mode="valid")


def plot_training_curves(checkpoints: pathlib.Path, path: pathlib.Path) -> int:
    """The paper's Figure 4 from the shipped runs' logs; returns how many runs it drew."""
    fig, axes = plt.subplots(len(SCENES), len(CURVES), figsize=(15, 4.2 * len(SCENES)), squeeze=False)
    n_runs = 0
    for row, scene in enumerate(SCENES):
        runs = read_runs(checkpoints, scene)
        n_runs += sum(len(seeds) for seeds in runs.values())
        for col, (key, label) in enumerate(CURVES):
            ax = axes[row, col]
            for agent, seeds in runs.items():
                length = min(len(s[0]) for s in seeds.values())
                steps = next(iter(seeds.values()))[0][:length]
                ys = np.stack([smooth(m[key][:length]) for _, m in seeds.values()])
                line, = ax.plot(steps, ys.mean(0), label=f"{agent} ({len(ys)} seed{'s' * (len(ys) > 1)})")
                if len(ys) > 1:
                    ax.fill_between(steps, ys.min(0), ys.max(0), color=line.get_color(), alpha=0.2)
            ax.set_title(f"{scene}: {label}")
            ax.set_xlabel("env steps")
            if row == 0 and col == 0 and runs:
                ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return n_runs


def plot_behaviour(checkpoints: pathlib.Path, path: pathlib.Path, steps: int) -> list:
    names = list(PLANNERS) + [a for a in AGENTS if any(policy_path(checkpoints, s, a).exists() for s in SCENES)]
    fig, axes = plt.subplots(len(names), len(SCENES), figsize=(13, 1.6 * len(names) + 1), squeeze=False)
    for col, scene in enumerate(SCENES):
        env = make(scene)
        params = env.make_params(difficulty=5)
        lay = params.layout
        for row, name in enumerate(names):
            ax = axes[row, col]
            policy = name if name in PLANNERS else policy_path(checkpoints, scene, name)
            if name not in PLANNERS and not policy.exists():
                ax.text(0.5, 0.5, "missing", ha="center", va="center", transform=ax.transAxes)
            else:
                act = policy_for(str(policy), env, params)
                log = evaluate.evaluation_log(act, env, params, steps, 64, jax.random.PRNGKey(0),
                                       extra=("progress", "lateral_offset"))
                pts = ax.scatter(log["progress"].ravel(), log["lateral_offset"].ravel(),
                                 c=log["speed"].ravel(), s=2, cmap="viridis", vmin=0.0,
                                 vmax=float(lay.road.speed_limit) + 2.0)
                fig.colorbar(pts, ax=ax, label="m/s", pad=0.01)
            ax.set_xlim(0.0, float(lay.road.length))
            ax.set_ylim(-1.8, 1.8)
            if lay.crosswalk is not None:
                ax.axvspan(float(lay.crosswalk.s), float(lay.crosswalk.s) + float(lay.crosswalk.width),
                           color="grey", alpha=0.3)
            ax.set_ylabel(f"{name}\nl (m)")
            if row == 0:
                ax.set_title(f"{scene}, difficulty 5: ego position, coloured by speed")
            if row == len(names) - 1:
                ax.set_xlabel("s along the road (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return names


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoints", type=pathlib.Path, default=DEFAULT_CHECKPOINTS)
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    parser.add_argument("--episodes-steps", type=int, default=3000, help="env steps per behaviour panel")
    args = parser.parse_args(argv)
    if args.episodes_steps <= 0:
        parser.error("--episodes-steps must be > 0")
    if not args.checkpoints.is_dir():
        parser.error(f"--checkpoints {args.checkpoints}: no such folder (the shipped agents are in checkpoints/)")
    try:
        check_writable(args.out)
    except ValueError as e:
        parser.error(str(e))
    args.out.mkdir(parents=True, exist_ok=True)
    n = plot_training_curves(args.checkpoints, args.out / "training_curves.png")
    print(f"wrote {args.out / 'training_curves.png'} ({n} runs)")
    try:
        names = plot_behaviour(args.checkpoints, args.out / "behaviour.png", args.episodes_steps)
    except PolicyFileError as e:
        parser.exit(2, f"error: {e}\n")
    print(f"wrote {args.out / 'behaviour.png'} ({', '.join(names)})")


if __name__ == "__main__":
    main()
