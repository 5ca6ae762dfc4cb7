"""Does Table 1 hold in real SUMO? The paper's Table 1 in SUMO beside the same episodes in JAX.

    python -m benchmarks.eval_sumo [--agents fixed aware qr-dqn ...] [--policy NAME=PATH ...]
        [--seeds 0 | all | K ...] [--scenes curved_road pedestrian_crossing] [--episodes 100]
        [--scene-seed 0] [--workers 2] [--difficulty 5] [--checkpoints checkpoints]
        [--out DIR] [--resume]

With no arguments: the three planners and training seed 0 of every shipped agent
(CHECKPOINTS/SCENE/AGENT/seed0/policy-seed0.msgpack) in both scenes, 100 episodes each at
difficulty 5, over 2 SUMO worker processes, into a fresh folder runs/eval_sumo/YYYYMMDD-HHMMSS
(git ignores runs/); `--seeds all` evaluates every shipped seed, the full table. Episode i's
scene is drawn by the JAX env from (--scene-seed, i), the same scenes for every policy and seed,
run in SUMO (`sumo_bridge.SumoEnv`) and, for the comparison, replayed in the JAX simulator.

Every SUMO episode is appended to OUT/episodes.jsonl as it ends, with the policy file's SHA-256
and the fingerprint of the simulator, agents' code, scene params, SUMO harness and SUMO version
(`sumo_bridge.evaluation.fingerprint`). Earlier episodes are reused only when asked: `--out`
naming a folder of the same run (the same options, OUT/run.json), or `--resume` (the newest
folder under runs/eval_sumo/ of the same options, or `--out` a folder of another run, to add
this run to it); and then only records of the same policy file and fingerprint. A killed run
resumes where it stopped. OUT/table1_sumo.json gets, per agent and scene, each seed's SUMO and
JAX metrics, their gap (SUMO - JAX), how the paired episodes agree, and the summary over seeds:
the mean with a 95% stratified-bootstrap interval over seeds (rliable). A run that covers fewer
rows than the table1_sumo.json already in OUT writes its table beside it
(table1_sumo.DIGEST.json) and keeps the fuller one. One writer per folder (OUT/.jaxocc.lock).
The printed tables (one per scene) have the paper's layout, each cell "SUMO [interval] / JAX
(paper)"; the interval is over seeds where an agent has two or more, else over the episodes
(Wilson for the collision rate, normal for r_bar), as it is for the planners.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import pathlib
import signal
import sys
import time

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from jaxocc.agents.policies import PolicyFileError, policy_for
from jaxocc.evaluation import metrics
from jaxocc.files import FolderLock, atomic_write, check_writable
from jaxocc.evaluation.paper import PAPER
from jaxocc.evaluation.table import (AGENTS, DEFAULT_CHECKPOINTS, METRICS, PLANNERS, POLICY_FILE, SCENES, chosen_seeds,
                                     file_digest, interval, parse_seeds, policy_path, shipped_seeds)
from jaxocc.sim.env import make
from sumo_bridge import evaluation
from sumo_bridge.binaries import SumoNotFoundError, binary, libsumo

RUNS = pathlib.Path("runs/eval_sumo")  # the default output: a fresh folder here per run
DEFAULT_EPISODES = 100
# For the first line's estimate, from the main job alone on this project's 2-core machine
# (2,200 episodes of 22 policies in 5 min 3 s on 2 workers, 2026-12-18): seconds of one SUMO
# worker per episode, and per policy (its compiles and JAX replay).
WORKER_SECONDS_PER_EPISODE = 0.235
SECONDS_PER_POLICY = 2.0


def policies_for(args) -> dict:
    """scene -> [(name, training seed or None, policy)] from the options; raises ValueError
    with the valid names."""
    unknown = [a for a in args.agents or [] if a not in AGENTS + PLANNERS]
    if unknown:
        raise ValueError(f"unknown agent(s) {', '.join(unknown)}; valid agents: {', '.join(PLANNERS + AGENTS)}")
    bad = [s for s in args.scenes if s not in SCENES]
    if bad:
        raise ValueError(f"unknown scene(s) {', '.join(bad)}; valid scenes: {', '.join(SCENES)}")
    seeds = parse_seeds(args.seeds)
    wanted = AGENTS if args.agents is None and not args.policy else [a for a in args.agents or [] if a in AGENTS]
    if wanted and not args.checkpoints.is_dir():
        raise ValueError(f"--checkpoints {args.checkpoints} is not a folder (the shipped agents live in "
                         f"{DEFAULT_CHECKPOINTS}/SCENE/AGENT/seedK/{POLICY_FILE}); name the folder that holds them")
    extra = []
    for item in args.policy or []:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"--policy takes NAME=PATH, got {item!r}")
        if name in AGENTS + PLANNERS or name in [n for n, _, _ in extra]:
            raise ValueError(f"--policy name {name!r} is taken (a shipped agent, a planner or another --policy): "
                             "give each extra policy a name of its own")
        extra.append((name, None, path))
    out = {}
    for scene in args.scenes:
        chosen = []
        names = args.agents if args.agents is not None else (list(PLANNERS) + list(AGENTS) if not extra else [])
        for name in names:
            if name in PLANNERS:
                chosen.append((name, None, name))
                continue
            ks = chosen_seeds(args.checkpoints, scene, name, seeds)
            if not ks and args.agents is not None:
                raise ValueError(f"no shipped policy for {name!r} on {scene!r} with seeds {' '.join(args.seeds)} "
                                 f"(shipped seeds: {shipped_seeds(args.checkpoints, scene, name) or 'none'}, "
                                 f"under {args.checkpoints / scene / name}/seedK/{POLICY_FILE})")
            chosen += [(name, k, str(policy_path(args.checkpoints, scene, name, k))) for k in ks]
        out[scene] = chosen + extra
    return out


def check_policies(plan: dict, difficulty: int) -> None:
    """Load every policy once here, so a bad file fails before any SUMO starts."""
    for scene, chosen in plan.items():
        env = make(scene)
        params = env.make_params(difficulty=difficulty)
        for _, _, policy in chosen:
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


def cell(row: dict, key: str, paper) -> str:
    """"SUMO [interval] / JAX (paper)" of a row's metric."""
    fmt = lambda v: "-" if v != v else f"{v:.2f}"  # noqa: E731  (nan -> "-")
    sumo, band = row["sumo"][key], interval(row["sumo"], key)
    text = fmt(sumo) + ("" if band is None else f" [{band[0]:.2f}, {band[1]:.2f}]")
    return f"{text} / {fmt(row['jax'][key])} ({'-' if paper is None else f'{paper:g}'})"


def markdown(table: dict) -> str:
    """One table per scene: the paper's agents, then the planners, then extra policies."""
    out = []
    for scene in [s for s in SCENES if s in table]:
        rows = table[scene]
        out += [f"{scene} (SUMO [95% interval] / JAX (paper)):\n",
                "| agent | seeds | " + " | ".join(label for _, label in METRICS) + " |",
                "|" + "---|" * (2 + len(METRICS))]
        for name in AGENTS + PLANNERS + tuple(sorted(set(rows) - set(AGENTS + PLANNERS))):
            row = rows.get(name)
            if row is None:
                if name in AGENTS + PLANNERS:
                    out.append(f"| {name} | - | " + " | ".join(["missing"] * len(METRICS)) + " |")
                continue
            paper = PAPER.get(name)
            cells = [cell(row["summary"], key, None if paper is None else paper[key][SCENES.index(scene)])
                     for key, _ in METRICS]
            seeds = ",".join(str(k) for k in row["seeds"]) or "-"
            out.append(f"| {name} | {seeds} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def evaluated(seed, policy: str, eps: list, by_key: dict) -> dict:
    """One policy's paired SUMO and JAX episodes (`by_key`: record key -> SUMO record): metrics,
    gap and agreement."""
    sumo_recs = [by_key[ep.key] for ep in eps]
    jax_recs = evaluation.jax_episodes(eps)
    sumo_m = metrics.summarise(evaluation.log_of(sumo_recs))
    jax_m = metrics.summarise(evaluation.log_of(jax_recs))
    return {"policy": policy, "seed": seed, "sumo": sumo_m, "jax": jax_m,
            "gap": {k: sumo_m[k] - jax_m[k] for k, _ in METRICS},
            "agreement": agreement(sumo_recs, jax_recs),
            "sumo_collision_report_agrees": sum(r["collision"] == r["sumo_collision"] for r in sumo_recs),
            "episodes": len(sumo_recs)}


def summary_over_seeds(per_seed: list) -> dict:
    """A row's SUMO and JAX summaries (`metrics.seed_summary` of each side)."""
    return {side: metrics.seed_summary([p[side] for p in per_seed]) for side in ("sumo", "jax")}


def run_options(args) -> dict:
    """The options that make a run: what OUT/run.json records and a resumed run must match."""
    return {"agents": args.agents, "policy": args.policy, "seeds": args.seeds, "scenes": args.scenes,
            "episodes": args.episodes, "scene_seed": args.scene_seed, "difficulty": args.difficulty,
            "checkpoints": str(args.checkpoints)}


def saved_options(folder: pathlib.Path):
    """The run options in FOLDER/run.json (None where there is none or it is not a run file)."""
    try:
        saved = json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        return None
    return saved.get("options") if isinstance(saved, dict) else None


def holds_results(folder: pathlib.Path) -> bool:
    return any((folder / name).exists() for name in ("episodes.jsonl", "table1_sumo.json"))


def output_folder(args, options: dict) -> tuple[pathlib.Path, str]:
    """(OUT, why it was chosen) from --out and --resume; raises ValueError where OUT holds
    another run's results and --resume was not given (nothing is reused without asking)."""
    if args.out is None and args.resume:
        same = sorted(d for d in RUNS.glob("*") if d.is_dir() and saved_options(d) == options)
        if not same:
            raise ValueError(f"--resume: no earlier run of these options under {RUNS}/; run without --resume to "
                             "start one, or name its folder with --out")
        return same[-1], "resuming the newest earlier run of these options"
    if args.out is None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        out, n = RUNS / stamp, 1
        while out.exists():
            n += 1
            out = RUNS / f"{stamp}-{n}"
        return out, "a fresh folder (--out DIR to choose one, --resume to continue the last run)"
    if not holds_results(args.out):
        return args.out, "--out"
    saved = saved_options(args.out)
    if saved == options:
        return args.out, "--out, a folder of the same run: resuming it"
    if args.resume:
        return args.out, "--out with --resume: adding this run to the results there"
    if saved is None:
        what = "results of an earlier run without a run.json"
    else:
        what = "results of a run of other options (" + ", ".join(
            f"{k}: there {saved.get(k)!r}, now {v!r}" for k, v in options.items() if saved.get(k) != v) + ")"
    raise ValueError(f"{args.out} holds {what}; pass --resume to add this run to them (only episodes of the same "
                     "policy files, simulator, harness and SUMO are reused), or choose another --out")


def cells(table: dict) -> set:
    """The (scene, name, training seed) rows of a table1_sumo.json table."""
    return {(scene, name, p.get("seed")) for scene, rows in table.items() for name, row in rows.items()
            for p in row.get("per_seed", [])}


def table_path(out: pathlib.Path, table: dict) -> tuple[pathlib.Path, str]:
    """Where this run's table goes: OUT/table1_sumo.json, unless the one there has rows this run
    lacks (or is not a table): then OUT/table1_sumo.DIGEST.json beside it, so a subset run never
    replaces a fuller table. (path, a note saying which; "" for the plain case)."""
    path = out / "table1_sumo.json"
    if not path.exists():
        return path, ""
    try:
        old = cells(json.loads(path.read_text())["table"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        old = None
    new = cells(table)
    if old is not None and old <= new:
        return path, ""
    digest = hashlib.sha256(json.dumps(sorted(map(str, new))).encode()).hexdigest()[:8]
    other = out / f"table1_sumo.{digest}.json"
    why = ("is not a table1_sumo file" if old is None
           else f"has {len(old - new)} of its {len(old)} rows that this run ({len(new)} rows) lacks")
    return other, f"{path} {why}: it is kept, and this run's table went to {other}"


def estimate_minutes(todo: int, policies: int, workers: int) -> float:
    """About how long `todo` SUMO episodes of `policies` policies take on `workers` workers."""
    return (todo * WORKER_SECONDS_PER_EPISODE / min(workers, max(policies, 1)) + policies * SECONDS_PER_POLICY) / 60


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--agents", nargs="+", default=None, help=f"of: {', '.join(PLANNERS + AGENTS)}")
    parser.add_argument("--policy", nargs="+", default=None, metavar="NAME=PATH", help="extra policy files")
    parser.add_argument("--seeds", nargs="+", default=["0"], help="training seeds (ids, not a count): 0 (default), all, or K ...")
    parser.add_argument("--scenes", nargs="+", default=list(SCENES))
    parser.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help="episodes per policy, scene and seed")
    parser.add_argument("--scene-seed", type=int, default=0, help="episode i's scene is drawn from (this, i)")
    parser.add_argument("--workers", type=int, default=2, help="SUMO worker processes")
    parser.add_argument("--difficulty", type=int, default=5)
    parser.add_argument("--checkpoints", type=pathlib.Path, default=DEFAULT_CHECKPOINTS)
    parser.add_argument("--out", type=pathlib.Path, default=None,
                        help=f"results folder (default: a fresh {RUNS}/YYYYMMDD-HHMMSS)")
    parser.add_argument("--resume", action="store_true", help="reuse earlier episodes: the newest run of these "
                        f"options under {RUNS}/, or add to the results in --out")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    for name in ("episodes", "workers"):
        if getattr(args, name) <= 0:
            parser.error(f"--{name} must be > 0")
    if not 1 <= args.difficulty <= 5:
        parser.error("--difficulty must be in 1..5")
    if args.scene_seed < 0:
        parser.error("--scene-seed must be >= 0")

    command = "python -m benchmarks.eval_sumo " + " ".join(sys.argv[1:] if argv is None else argv)
    options = run_options(args)
    lock = None
    try:
        binary("sumo"), binary("netconvert"), libsumo()
        plan = policies_for(args)
        out, why = output_folder(args, options)
        check_writable(out)
        check_policies(plan, args.difficulty)
        lock = FolderLock(out, command).acquire()
        jsonl = out / "episodes.jsonl"
        before = evaluation.read_records(jsonl)
    except (ValueError, PolicyFileError, SumoNotFoundError) as e:  # FolderLockedError, RecordsError among them
        if lock is not None:
            lock.release()
        parser.exit(2, f"error: {e}\n")
    try:
        return _evaluate(args, plan, out, why, jsonl, before, command, options)
    except KeyboardInterrupt:
        print(f"stopped: the finished episodes are in {jsonl}; rerun with --out {out} to resume", file=sys.stderr)
        sys.exit(130)
    finally:
        lock.release()


def _evaluate(args, plan: dict, out: pathlib.Path, why: str, jsonl: pathlib.Path, before: list, command: str,
              options: dict) -> dict:
    """main's work, while it holds OUT's lock: the SUMO episodes, the JAX replays, the table."""
    digests = {policy: ("" if policy in PLANNERS else file_digest(policy))
               for chosen in plan.values() for _, _, policy in chosen}
    episodes = {(scene, name, policy): [evaluation.Episode(name, policy, scene, args.difficulty, args.scene_seed, i,
                                                           digests[policy],
                                                           evaluation.fingerprint(scene, args.difficulty))
                                        for i in range(args.episodes)]
                for scene, chosen in plan.items() for name, _, policy in chosen}
    flat = [ep for eps in episodes.values() for ep in eps]
    done_before = {evaluation.record_key(r) for r in before}
    resumed = sum(ep.key in done_before for ep in flat)
    # The same episode (name, policy, scene, difficulty, scene seed, index) made by another
    # policy file or fingerprint: kept in the file, not reused.
    stale = {k[:2] + k[3:7] for k in done_before} & {ep.key[:2] + ep.key[3:7] for ep in flat if ep.key not in done_before}
    minutes = estimate_minutes(len(flat) - resumed, len(episodes), args.workers)
    print(f"eval_sumo: {len(flat)} SUMO episodes and their JAX replays into {out}/ ({why}); "
          f"{resumed} reused, {len(flat) - resumed} to run on {args.workers} workers: about {minutes:.0f} min",
          flush=True)
    if stale:
        print(f"note: {len(stale)} of these episodes in {jsonl} were made by another policy file, simulator, "
              "harness or SUMO version (their fingerprint differs): they are run again (the old records are kept)",
              flush=True)
    if not (out / "run.json").exists():
        atomic_write(out / "run.json", json.dumps({"command": command, "options": options}, indent=2))

    start = time.perf_counter()
    if args.no_progress:
        records = evaluation.run(flat, jsonl, args.workers)
    else:
        with Progress(TextColumn("SUMO episodes"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn()) as bar:
            task = bar.add_task("sumo", total=len(flat), completed=resumed)
            records = evaluation.run(flat, jsonl, args.workers, on_record=lambda rec, pool: bar.advance(task))
    sumo_seconds = time.perf_counter() - start

    by_key = {evaluation.record_key(r): r for r in records}
    table: dict = {}
    for scene, chosen in plan.items():
        table[scene] = {}
        for name in dict.fromkeys(n for n, _, _ in chosen):
            per_seed = [evaluated(seed, policy, episodes[(scene, name, policy)], by_key)
                        for n, seed, policy in chosen if n == name]
            table[scene][name] = {"seeds": [p["seed"] for p in per_seed if p["seed"] is not None],
                                  "per_seed": per_seed, "summary": summary_over_seeds(per_seed)}
            for p in per_seed:
                sm, jm, g = p["sumo"], p["jax"], p["agreement"]
                label = name if p["seed"] is None else f"{name} seed {p['seed']}"
                lo, hi = g["sumo_collision_pct_ci"]
                print(f"{scene:20s} {label:18s} SUMO coll {sm['collision_pct']:6.2f}% [{lo:.1f}, {hi:.1f}] "
                      f"v {sm['v_bar']:5.2f} r {sm['r_bar']:6.1f} | JAX coll {jm['collision_pct']:6.2f}% "
                      f"v {jm['v_bar']:5.2f} | SUMO - JAX {g['collision_gap_pts']:+.2f} +- "
                      f"{g['collision_gap_ci_half_pts']:.2f} pts, same outcome {g['same_outcome_pct']:.1f}%, "
                      f"SUMO's own report agrees {p['sumo_collision_report_agrees']}/{p['episodes']}", flush=True)
    elapsed = time.perf_counter() - start
    result = {"command": command, "episodes_per_policy_scene_seed": args.episodes, "scene_seed": args.scene_seed,
              "difficulty": args.difficulty, "workers": args.workers,
              "fingerprints": {scene: evaluation.fingerprint(scene, args.difficulty) for scene in plan},
              "sumo_episodes_run": len(flat) - resumed, "sumo_seconds_this_run": sumo_seconds,
              "seconds_this_run": elapsed, "table": table}
    path, note = table_path(out, table)
    atomic_write(path, json.dumps(result, indent=2))
    print()
    print(markdown(table))
    if note:
        print(f"note: {note}")
    print(f"{len(flat) - resumed} SUMO episodes run in {sumo_seconds / 60:.1f} min ({elapsed / 60:.1f} min with the "
          f"JAX replays and the table), {resumed} reused; wrote {path} and {jsonl}")
    return result


if __name__ == "__main__":
    # A SIGTERM (a session's end, `kill`) stops the run as Ctrl-C does: the pool closes, the
    # finished episodes are on disk, and the same command with --out resumes.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    main()
