"""The paper's Table 1 in real SUMO, beside the same episodes in the JAX simulator.

    python -m benchmarks.eval_sumo [--agents fixed aware qr-dqn ...] [--policy NAME=PATH ...]
        [--scenes curved_road pedestrian_crossing] [--episodes 60] [--seeds 1] [--seed 0]
        [--workers 2] [--difficulty 5] [--checkpoints checkpoints] [--out benchmarks/results/sumo]

With no arguments: the three planners and every shipped agent (CHECKPOINTS/SCENE/AGENT/
policy-seed0.msgpack) in both scenes, 60 episodes each at difficulty 5, over 2 SUMO worker
processes. Each episode's scene is drawn by the JAX env from (seed, episode), run in SUMO
(`sumo_bridge.SumoEnv`) and, for the comparison, replayed in the JAX simulator.

Every SUMO episode is appended to OUT/episodes.jsonl as it ends; rerunning with the same --out
resumes where a killed run stopped. OUT/table1_sumo.json gets, per agent and scene, the SUMO
and JAX metrics, their gap (SUMO - JAX) and how often SUMO's own collision report agreed with
our footprint check. The printed table has the paper's layout, each cell "SUMO / JAX (gap)".
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from jaxocc.agents.policies import PolicyFileError, policy_for
from jaxocc.evaluation import metrics
from jaxocc.files import check_writable
from jaxocc.evaluation.table import AGENTS, DEFAULT_CHECKPOINTS, METRICS, PLANNERS, SCENES, policy_path
from jaxocc.sim.env import make
from sumo_bridge import evaluation
from sumo_bridge.binaries import SumoNotFoundError, binary, libsumo

DEFAULT_OUT = pathlib.Path("benchmarks/results/sumo")
DEFAULT_EPISODES = 60


def policies_for(args) -> dict:
    """scene -> {name: policy} from the options; raises ValueError with the valid names."""
    unknown = [a for a in args.agents or [] if a not in AGENTS + PLANNERS]
    if unknown:
        raise ValueError(f"unknown agent(s) {', '.join(unknown)}; valid agents: {', '.join(PLANNERS + AGENTS)}")
    bad = [s for s in args.scenes if s not in SCENES]
    if bad:
        raise ValueError(f"unknown scene(s) {', '.join(bad)}; valid scenes: {', '.join(SCENES)}")
    extra = {}
    for item in args.policy or []:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"--policy takes NAME=PATH, got {item!r}")
        extra[name] = path
    out = {}
    for scene in args.scenes:
        chosen = {}
        names = args.agents if args.agents is not None else (list(PLANNERS) + list(AGENTS) if not extra else [])
        for name in names:
            if name in PLANNERS:
                chosen[name] = name
            elif policy_path(args.checkpoints, scene, name).exists():
                chosen[name] = str(policy_path(args.checkpoints, scene, name))
            elif args.agents is not None:
                raise ValueError(f"no shipped policy for {name!r} on {scene!r} "
                                 f"({policy_path(args.checkpoints, scene, name)} is missing)")
        chosen.update(extra)
        out[scene] = chosen
    return out


def check_policies(plan: dict, difficulty: int) -> None:
    """Load every policy once here, so a bad file fails before any SUMO starts."""
    for scene, chosen in plan.items():
        env = make(scene)
        params = env.make_params(difficulty=difficulty)
        for policy in chosen.values():
            policy_for(policy, env, params)


def agreement(sumo_recs: list, jax_recs: list) -> dict:
    """How the paired episodes' collisions agree: each simulator's rate with its 95% Wilson
    interval (%), the paired difference SUMO - JAX with its normal 95% half-width (points), and
    the % of episodes that end the same way (collision or not)."""
    a = [bool(r["collision"]) for r in sumo_recs]
    b = [bool(r["collision"]) for r in jax_recs]
    diff, half = metrics.mean_ci([100.0 * (x - y) for x, y in zip(a, b)])
    return {"sumo_collision_pct_ci": metrics.wilson_ci(sum(a), len(a)),
            "jax_collision_pct_ci": metrics.wilson_ci(sum(b), len(b)),
            "collision_gap_pts": diff, "collision_gap_ci_half_pts": half,
            "same_outcome_pct": 100.0 * sum(x == y for x, y in zip(a, b)) / max(len(a), 1)}


def cell(sumo, jax_value) -> str:
    fmt = lambda v: "-" if v != v else f"{v:.2f}"  # noqa: E731  (nan -> "-")
    return f"{fmt(sumo)} / {fmt(jax_value)} ({fmt(sumo - jax_value)})"


def markdown(table: dict) -> str:
    scenes = [s for s in SCENES if s in table]
    head = "| agent | " + " | ".join(f"{label} {scene}" for scene in scenes for _, label in METRICS) + " |"
    lines = [head, "|" + "---|" * (1 + len(scenes) * len(METRICS))]
    for name in PLANNERS + AGENTS + tuple(sorted({n for s in scenes for n in table[s]} - set(PLANNERS + AGENTS))):
        if not any(name in table[s] for s in scenes):
            continue
        cells = []
        for scene in scenes:
            row = table[scene].get(name)
            for key, _ in METRICS:
                cells.append("missing" if row is None else cell(row["sumo"][key], row["jax"][key]))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", nargs="+", default=None, help=f"of: {', '.join(PLANNERS + AGENTS)}")
    parser.add_argument("--policy", nargs="+", default=None, metavar="NAME=PATH", help="extra policy files")
    parser.add_argument("--scenes", nargs="+", default=list(SCENES))
    parser.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help="episodes per agent, scene and seed")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2, help="SUMO worker processes")
    parser.add_argument("--difficulty", type=int, default=5)
    parser.add_argument("--checkpoints", type=pathlib.Path, default=DEFAULT_CHECKPOINTS)
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    for name in ("episodes", "seeds", "workers"):
        if getattr(args, name) <= 0:
            parser.error(f"--{name} must be > 0")
    if not 1 <= args.difficulty <= 5:
        parser.error("--difficulty must be in 1..5")

    try:
        check_writable(args.out)
        binary("sumo"), binary("netconvert"), libsumo()
        plan = policies_for(args)
        check_policies(plan, args.difficulty)
    except (ValueError, PolicyFileError, SumoNotFoundError) as e:
        parser.exit(2, f"error: {e}\n")

    episodes = [evaluation.Episode(name, policy, scene, args.difficulty, seed, i)
                for scene, chosen in plan.items() for name, policy in chosen.items()
                for seed in range(args.seed, args.seed + args.seeds) for i in range(args.episodes)]
    args.out.mkdir(parents=True, exist_ok=True)
    jsonl = args.out / "episodes.jsonl"
    done_before = {evaluation.record_key(r) for r in evaluation.read_records(jsonl)}
    resumed = sum(ep.key in done_before for ep in episodes)
    print(f"{len(episodes)} SUMO episodes ({resumed} already in {jsonl}), {args.workers} workers", flush=True)

    start = time.perf_counter()
    if args.no_progress:
        records = evaluation.run(episodes, jsonl, args.workers)
    else:
        with Progress(TextColumn("SUMO episodes"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn()) as bar:
            task = bar.add_task("sumo", total=len(episodes), completed=resumed)
            records = evaluation.run(episodes, jsonl, args.workers, on_record=lambda rec, pool: bar.advance(task))
    sumo_seconds = time.perf_counter() - start

    table: dict = {}
    for scene, chosen in plan.items():
        table[scene] = {}
        for name in chosen:
            eps = [ep for ep in episodes if ep.name == name and ep.scene == scene]
            sumo_recs = [r for r in records if r["name"] == name and r["scene"] == scene]
            jax_recs = evaluation.jax_episodes(eps)
            sumo_m = metrics.summarise(evaluation.log_of(sumo_recs))
            jax_m = metrics.summarise(evaluation.log_of(jax_recs))
            table[scene][name] = {
                "policy": chosen[name], "sumo": sumo_m, "jax": jax_m,
                "gap": {k: sumo_m[k] - jax_m[k] for k, _ in METRICS},
                "same_outcome_episodes": sum(a["collision"] == b["collision"] for a, b in zip(sumo_recs, jax_recs)),
                "agreement": agreement(sumo_recs, jax_recs),
                "sumo_collision_report_agrees": sum(r["collision"] == r["sumo_collision"] for r in sumo_recs),
                "episodes": len(sumo_recs),
            }
            s = table[scene][name]
            print(f"{scene:20s} {name:12s} SUMO coll {sumo_m['collision_pct']:6.2f}% v {sumo_m['v_bar']:5.2f} | "
                  f"JAX coll {jax_m['collision_pct']:6.2f}% v {jax_m['v_bar']:5.2f} | SUMO's own report agrees "
                  f"{s['sumo_collision_report_agrees']}/{s['episodes']}", flush=True)
            g = s["agreement"]
            print(f"{'':33s} collisions SUMO - JAX {g['collision_gap_pts']:+.2f} +- {g['collision_gap_ci_half_pts']:.2f} "
                  f"pts, same outcome in {g['same_outcome_pct']:.1f}% of episodes", flush=True)
    result = {"command": "python -m benchmarks.eval_sumo " + " ".join(sys.argv[1:] if argv is None else argv),
              "episodes_per_agent_scene_seed": args.episodes, "seeds": args.seeds, "seed": args.seed,
              "difficulty": args.difficulty, "workers": args.workers,
              "sumo_seconds_this_run": sumo_seconds, "table": table}
    path = args.out / "table1_sumo.json"
    path.write_text(json.dumps(result, indent=2))
    print()
    print(markdown(table))
    print(f"\nwrote {path} and {jsonl}")
    return result


if __name__ == "__main__":
    main()
