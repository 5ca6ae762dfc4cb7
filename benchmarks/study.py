"""What do the paper's agents do here over seeds? The grid of runs (agents x scenes x seeds), evaluated.

    python -m benchmarks.study [--agents qr-dqn cqr-dqn-pi ...] [--scenes curved_road ...]
        [--seeds 3] [--steps 500000] [--set KEY=VALUE ...] [--eval-steps 10000]
        [--out runs/study] [--ship checkpoints [--overwrite]] [--jobs 2] [--ray ADDRESS] [--no-progress]

Each run is `python -m jaxocc.train` of one agent, scene and seed into OUT/SCENE/AGENT/seedK
(its log in train.log there), then `python -m jaxocc.evaluate` of its policy into eval.json;
`--ship DIR` copies each done run, without its checkpoint (the replay buffer), to
DIR/SCENE/AGENT/seedK, and a run DIR already holds from a study of the same grid is copied back
and counts as done (a fresh clone has checkpoints/ but not runs/). A DIR/SCENE/AGENT/seedK that
holds a run of another config (steps, settings, evaluation steps, ...) is never overwritten by
accident: the study refuses before anything trains, naming both, unless `--overwrite` is given.
By default the runs go to this machine's cores, one run per core (pinned to it), the rest queued;
with `--ray ADDRESS` (or `auto`) they are Ray tasks on an existing cluster (`pip install
'.[cluster]'`; OUT must be on a file system every node sees). A progress table shows each
running run's env steps, speed and ETA.

OUT/study.json indexes the grid: each run's command, status (queued, running, trained, done,
failed, stopped), log and outputs, rewritten on every change. Every run is resumable: a study
killed and rerun with the same command continues each unfinished run from its checkpoint and
never trains a finished one twice; a failed run is reported with the end of its log and does not
stop the others (a rerun retries it). A study folder written by a different grid, an unknown
agent or scene, or a Ray address that cannot be reached stops with exit code 2 before anything
trains. One supervisor per OUT (OUT/.jaxocc.lock; a second one exits 2 naming the first). A
supervisor that ends in any way stops the runs it started (a Ctrl-C, SIGTERM or error marks them
stopped in study.json; a hard kill ends them through the kernel, `jaxocc.processes`).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import shutil
import signal
import socket
import subprocess
import sys
import time

from rich.live import Live
from rich.table import Table

from jaxocc import agents
from jaxocc.files import FolderLock, atomic_write, check_writable
from jaxocc.processes import child_env
from jaxocc.sim.scenes import SCENES
from jaxocc.training.config import RunConfig, apart_from_loop, loop_dict, parse_settings, recorded_loop, resolved

DEFAULT_OUT = pathlib.Path("runs/study")
POLICY = "policy-seed0.msgpack"
SHIPPED_FILES = (POLICY, "metrics.jsonl", "run.json", "train.log", "eval.json")  # not the checkpoint
LOG_TAIL = 12  # lines of a failed run's log shown


class StudyError(ValueError):
    """The study cannot start (bad grid, mismatched folder, unreachable cluster)."""


@dataclasses.dataclass
class Task:
    """One run of the grid and where it stands."""

    agent: str
    scene: str
    seed: int
    folder: pathlib.Path
    status: str = "queued"
    returncode: int | None = None
    env_steps: int = 0
    speed: float = 0.0  # env steps/s of its last chunk

    @property
    def name(self) -> str:
        return f"{self.agent}/{self.scene}/seed{self.seed}"


def grid_of(args) -> dict:
    """The grid the options describe (what study.json must match to resume)."""
    grid = {"agents": list(args.agents), "scenes": list(args.scenes), "seeds": list(range(args.seeds)),
            "steps": args.steps, "settings": dict(parse_settings(args.set)), "eval_steps": args.eval_steps,
            "checkpoint_every": args.checkpoint_every}
    if args.snapshots:  # only when set, so the indexes of studies without it still match
        grid["snapshots"] = True
    # The LoopConfig each scene's runs train with (defaults and settings), so that a change of a
    # default never mixes two budgets in one study (`grid_record`).
    grid["loop"] = {scene: loop_dict(RunConfig(agent=args.agents[0], scenario=scene,
                                               settings=tuple(grid["settings"].items())).loop_config())
                    for scene in args.scenes}
    return grid


def grid_record(grid: dict) -> dict:
    """`grid` as two grids that train alike compare: its loop settings replaced by each scene's
    whole LoopConfig under "loop" (a grid written before 0.5.0 has none: the defaults then,
    `jaxocc.training.config.recorded_loop`)."""
    settings, scenes = dict(grid.get("settings", {})), list(grid.get("scenes", []))
    loops = grid.get("loop") or {s: recorded_loop({"scenario": s, "settings": settings}, None) for s in scenes}
    return dict(grid, settings=apart_from_loop(settings), loop=loops)


def grid_difference(old: dict, new: dict) -> str:
    """What differs between two `grid_record`s, ', '-joined ('name: folder A, now B'; a loop
    field per scene)."""
    out = [f"{k}: folder {old.get(k)!r}, now {new.get(k)!r}" for k in list(new) + [k for k in old if k not in new]
           if k != "loop" and old.get(k) != new.get(k)]
    for scene in sorted(set(old.get("loop", {})) | set(new.get("loop", {}))):
        a, b = old.get("loop", {}).get(scene, {}), new.get("loop", {}).get(scene, {})
        out += [f"{k} ({scene}): folder {a.get(k)!r}, now {b.get(k)!r}" for k in sorted(set(a) | set(b))
                if a.get(k) != b.get(k)]
    return ", ".join(out)


def check_grid(args) -> dict:
    unknown = [a for a in args.agents if a not in agents.AGENTS]
    if unknown:
        raise StudyError(f"unknown agent(s) {', '.join(unknown)}; valid agents: {', '.join(agents.AGENTS)}")
    bad = [s for s in args.scenes if s not in SCENES]
    if bad:
        raise StudyError(f"unknown scene(s) {', '.join(bad)}; valid scenes: {', '.join(SCENES)}")
    for name in ("seeds", "steps", "eval_steps", "checkpoint_every"):
        if getattr(args, name) <= 0:
            raise StudyError(f"--{name.replace('_', '-')} must be > 0, got {getattr(args, name)}")
    short = [s for s in args.scenes if args.eval_steps < SCENES[s].time_limit]
    if short:
        raise StudyError(f"--eval-steps {args.eval_steps} is shorter than one episode of {short[0]} (its time limit "
                         f"is {SCENES[short[0]].time_limit} steps): every run's evaluation would be refused")
    grid = grid_of(args)
    for agent in args.agents:  # every override must be a setting of every agent (checked by the CLI too)
        RunConfig(agent=agent, settings=tuple(grid["settings"].items())).validate()
    if args.poll <= 0:
        raise StudyError(f"--poll must be > 0 seconds, got {args.poll}")
    index = args.out / "study.json"
    if index.exists():
        try:
            old = json.loads(index.read_text())["grid"]
            if not isinstance(old, dict):
                raise TypeError(f"its grid is a {type(old).__name__}")
            old_record = grid_record(old)
        except (ValueError, KeyError, TypeError, AttributeError) as e:
            raise StudyError(f"{index} is not a study index ({type(e).__name__}: {e}); choose another --out") from None
        new_record = grid_record(grid)
        if old_record != new_record:
            diff = grid_difference(old_record, new_record)
            raise StudyError(f"{args.out} holds a study of a different grid ({diff}); rerun with the same options "
                             "to resume it, or choose another --out")
    return grid


def train_command(task: Task, grid: dict) -> list[str]:
    """The `jaxocc.train` command of a task: --resume where a checkpoint holds its progress."""
    cmd = [sys.executable, "-m", "jaxocc.train", "--agent", task.agent, "--scenario", task.scene,
           "--seed", str(task.seed), "--steps", str(grid["steps"]), "--out", str(task.folder),
           "--checkpoint-every", str(grid["checkpoint_every"]), "--no-progress"]
    if grid.get("snapshots"):
        cmd.append("--snapshots")
    for key, value in grid["settings"].items():
        cmd += ["--set", f"{key}={value}"]
    if (task.folder / "checkpoint.msgpack").exists():
        cmd.append("--resume")
    return cmd


def eval_command(task: Task, grid: dict) -> list[str]:
    return [sys.executable, "-m", "jaxocc.evaluate", "--policy", str(task.folder / POLICY), "--scenario",
            task.scene, "--steps", str(grid["eval_steps"]), "--out", str(task.folder / "eval.json")]


def next_command(task: Task, grid: dict) -> list[str] | None:
    """What the task runs next (training, else its evaluation), None when it is done."""
    if not (task.folder / POLICY).exists():
        if not (task.folder / "checkpoint.msgpack").exists():
            # Killed before its first checkpoint: nothing to resume, so it starts afresh.
            for name in ("metrics.jsonl", "run.json"):
                (task.folder / name).unlink(missing_ok=True)
        return train_command(task, grid)
    if read_evaluation(task.folder) is None:  # missing, or damaged (an empty or torn file): evaluated again
        return eval_command(task, grid)
    return None


def read_evaluation(folder: pathlib.Path) -> dict | None:
    """FOLDER/eval.json, or None where it is missing or not an evaluation."""
    try:
        evaluation = json.loads((folder / "eval.json").read_text())
    except (OSError, ValueError):
        return None
    return evaluation if isinstance(evaluation, dict) and isinstance(evaluation.get("summary"), dict) else None


def read_progress(task: Task) -> None:
    """The env steps and speed of the task's last logged chunk."""
    path = task.folder / "metrics.jsonl"
    try:
        last = path.read_text().strip().splitlines()[-1]
        record = json.loads(last)
    except (OSError, IndexError, ValueError):
        return
    task.env_steps, task.speed = int(record["env_steps"]), float(record["env_steps_per_s"])


def log_tail(task: Task) -> str:
    try:
        lines = (task.folder / "train.log").read_text().splitlines()
    except OSError:
        return ""
    return "\n".join(lines[-LOG_TAIL:])


def write_index(out: pathlib.Path, grid: dict, tasks: list[Task]) -> None:
    runs = []
    for t in tasks:
        row = {"agent": t.agent, "scene": t.scene, "seed": t.seed, "folder": str(t.folder), "status": t.status,
               "returncode": t.returncode, "env_steps": t.env_steps, "log": str(t.folder / "train.log"),
               "command": " ".join(["python"] + train_command(t, grid)[1:]).replace(" --resume", "")}
        if (t.folder / POLICY).exists():
            row["policy"] = str(t.folder / POLICY)
        evaluation = read_evaluation(t.folder)
        if evaluation is not None:
            row["evaluation"] = evaluation["summary"]
        if t.status == "failed":
            row["log_tail"] = log_tail(t)
        runs.append(row)
    atomic_write(out / "study.json", json.dumps({"grid": grid, "runs": runs}, indent=2))


def ship(task: Task, dest: pathlib.Path) -> pathlib.Path:
    """Copy a done run's policy, log, metrics, config and evaluation (not its checkpoint, which
    holds the replay buffer) to DEST/SCENE/AGENT/seedK; returns that folder."""
    folder = shipped_folder(task, dest)
    folder.mkdir(parents=True, exist_ok=True)
    for name in SHIPPED_FILES:
        if (task.folder / name).exists():
            atomic_write(folder / name, (task.folder / name).read_bytes())
    return folder


def shipped_folder(task: Task, dest: pathlib.Path) -> pathlib.Path:
    return dest / task.scene / task.agent / f"seed{task.seed}"


def shipped_difference(task: Task, grid: dict, folder: pathlib.Path) -> str | None:
    """How the run shipped in `folder` differs from `task` of `grid` (its agent, scene, seed,
    steps, checkpoint interval, settings and evaluation steps): None where it is the same run,
    else what differs (or that the folder holds no readable run)."""
    try:
        record = json.loads((folder / "run.json").read_text())
        evaluation = json.loads((folder / "eval.json").read_text())
        if not isinstance(record["config"], dict) or not isinstance(evaluation, dict):
            raise TypeError("not a run")
        config = resolved(record["config"], record.get("loop"))  # settings apart from the loop's, and the loop
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return "no readable run.json and eval.json"
    if not (folder / POLICY).exists():
        return f"no {POLICY}"
    study = grid_record(grid)
    wanted = {"agent": task.agent, "scenario": task.scene, "seed": task.seed, "steps": grid["steps"],
              "checkpoint_every": grid["checkpoint_every"], "settings": study["settings"]}
    diffs = [f"{k} {config.get(k)!r} (this study: {v!r})" for k, v in wanted.items() if config.get(k) != v]
    loop, study_loop = config["loop"], study["loop"][task.scene]
    diffs += [f"{k} {loop.get(k)!r} (this study: {study_loop.get(k)!r})" for k in sorted(study_loop)
              if loop.get(k) != study_loop.get(k)]
    if evaluation.get("steps_per_seed") != grid["eval_steps"]:
        diffs.append(f"eval steps {evaluation.get('steps_per_seed')!r} (this study: {grid['eval_steps']!r})")
    return "; ".join(diffs) or None


def ship_conflicts(tasks: list[Task], grid: dict, dest: pathlib.Path) -> list[str]:
    """The runs `--ship DEST` would overwrite: a folder there holding any files that are not
    the same run of this grid (`shipped_difference`). One line each."""
    out = []
    for task in tasks:
        folder = shipped_folder(task, dest)
        if folder.is_dir() and any(folder.iterdir()):
            why = shipped_difference(task, grid, folder)
            if why is not None:
                out.append(f"{folder} holds a run of {why}")
    return out


def adopt_shipped(task: Task, grid: dict, dest: pathlib.Path) -> bool:
    """Copy back a run that DEST/SCENE/AGENT/seedK holds from an earlier study of the same grid
    (`shipped_difference` None), so that a fresh clone, which has the shipped runs but not runs/,
    never trains a shipped run twice. Returns whether it did; a shipped run of other options is
    left alone and this one trains."""
    folder = shipped_folder(task, dest)
    if shipped_difference(task, grid, folder) is not None:
        return False
    for name in SHIPPED_FILES:
        if (folder / name).exists():
            atomic_write(task.folder / name, (folder / name).read_bytes())
    return True


# ------------------------------------------------------------------------- executors
class LocalPool:
    """Runs commands as subprocesses, each pinned to one core of this machine."""

    def __init__(self, jobs: int):
        cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else list(range(jobs))
        self.cores = (cores * jobs)[:jobs]
        self.running: dict[int, tuple] = {}  # slot -> (task, Popen)

    def free_slots(self) -> list[int]:
        return [i for i in range(len(self.cores)) if i not in self.running]

    def start(self, slot: int, task: Task, cmd: list[str]) -> None:
        log = (task.folder / "train.log").open("a")
        log.write(f"$ {' '.join(['python'] + cmd[1:])}\n")
        log.flush()
        # Pinned by taskset (a preexec_fn would run Python in a fork of this JAX process).
        pin = ["taskset", "-c", str(self.cores[slot])] if shutil.which("taskset") else []
        proc = subprocess.Popen(pin + cmd, stdout=log, stderr=subprocess.STDOUT, env=child_env())
        log.close()
        self.running[slot] = (task, proc)

    def finished(self) -> list[tuple]:
        """(task, returncode) of every command that ended since the last call."""
        out = []
        for slot, (task, proc) in list(self.running.items()):
            if proc.poll() is not None:
                out.append((task, proc.returncode))
                del self.running[slot]
        return out

    def stop(self) -> list[Task]:
        stopped = []
        for task, proc in self.running.values():
            proc.terminate()
            proc.wait()
            stopped.append(task)
        self.running.clear()
        return stopped


class RayPool:
    """Runs commands as Ray tasks (one CPU each) on an existing cluster."""

    def __init__(self, address: str, jobs: int):
        try:
            import ray  # optional: pip install '.[cluster]'
        except ImportError:
            raise StudyError("--ray needs the ray package: pip install '.[cluster]'") from None
        self.ray = ray
        if not ray.is_initialized() and address != "auto":
            _check_reachable(address)
        try:
            if not ray.is_initialized():
                ray.init(address=address, log_to_driver=False)
        except Exception as e:  # ray raises ConnectionError, RuntimeError or its own types
            raise StudyError(f"cannot reach the Ray cluster at {address!r}: {e}") from None
        self.jobs = jobs or max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.remote = ray.remote(num_cpus=1)(_run_logged)
        self.running: dict = {}  # object ref -> task

    def free_slots(self) -> list[int]:
        return list(range(self.jobs - len(self.running)))

    def start(self, slot: int, task: Task, cmd: list[str]) -> None:
        self.running[self.remote.remote(cmd, str(task.folder / "train.log"))] = task

    def finished(self) -> list[tuple]:
        if not self.running:
            return []
        done, _ = self.ray.wait(list(self.running), num_returns=len(self.running), timeout=0)
        return [(self.running.pop(ref), self.ray.get(ref)) for ref in done]

    def stop(self) -> list[Task]:
        for ref in self.running:
            self.ray.cancel(ref, force=True)
        stopped = list(self.running.values())
        self.running.clear()
        return stopped


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """Fail fast on a HOST:PORT (or ray://HOST:PORT) that accepts no connection: ray.init
    itself retries such an address for minutes."""
    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except (OSError, ValueError) as e:
        raise StudyError(f"cannot reach the Ray cluster at {address!r}: {e}; start it (`ray start --head`) "
                         "or pass its HOST:PORT") from None


def _run_logged(cmd: list[str], log_path: str) -> int:
    """Run `cmd` with its output appended to `log_path`; its return code (a Ray task's body)."""
    with open(log_path, "a") as log:
        log.write(f"$ {' '.join(['python'] + cmd[1:])}\n")
        log.flush()
        cmd = [sys.executable] + cmd[1:]  # this node's interpreter
        return subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT).returncode


# ------------------------------------------------------------------------- the study
def progress_table(tasks: list[Task], total_steps: int) -> Table:
    table = Table(title="study")
    for col in ("run", "status", "env steps", "steps/s", "ETA"):
        table.add_column(col)
    counts: dict = {}
    for t in tasks:
        counts[t.status] = counts.get(t.status, 0) + 1
        if t.status == "running":
            eta = (total_steps - t.env_steps) / t.speed if t.speed else float("nan")
            table.add_row(t.name, t.status, f"{t.env_steps:,}", f"{t.speed:,.0f}",
                          "-" if eta != eta else f"{eta / 60:.1f} min")
    table.caption = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    return table


def tasks_of(args, grid: dict) -> list[Task]:
    """The grid's runs, seed by seed: every agent's seed 0 first, so a partial study already
    covers the grid."""
    return [Task(a, s, k, args.out / s / a / f"seed{k}") for k in grid["seeds"] for s in args.scenes
            for a in args.agents]


def run_study(args, grid: dict, pool, tasks: list[Task]) -> list[Task]:
    """Run `tasks` on `pool` until each is done or failed. However the supervisor ends (Ctrl-C,
    SIGTERM, an error), the runs it started are stopped, each resumable, and marked so."""
    for t in tasks:
        t.folder.mkdir(parents=True, exist_ok=True)
        if args.ship and next_command(t, grid) is not None and adopt_shipped(t, grid, args.ship):
            print(f"shipped already: {t.name} (from {args.ship})", flush=True)
        read_progress(t)
        if next_command(t, grid) is None:
            t.status = "done"
            if args.ship:
                ship(t, args.ship)
    write_index(args.out, grid, tasks)
    queue = [t for t in tasks if t.status != "done"]
    live = None if args.no_progress else Live(progress_table(tasks, grid["steps"]), refresh_per_second=1)
    say = (lambda msg: live.console.print(msg)) if live else (lambda msg: print(msg, flush=True))
    if live:
        live.start()
    try:
        while queue or pool.running:
            for task, code in pool.finished():
                task.returncode = code
                if code != 0:
                    task.status = "failed"
                    say(f"FAILED {task.name} (exit {code}); the end of {task.folder / 'train.log'}:\n{log_tail(task)}")
                elif next_command(task, grid) is None:
                    task.status = "done"
                    say(f"done {task.name}" + (f": shipped to {ship(task, args.ship)}" if args.ship else ""))
                else:
                    task.status = "trained"
                    queue.insert(0, task)  # its evaluation next
                write_index(args.out, grid, tasks)
            for slot in pool.free_slots():
                if not queue:
                    break
                task = queue.pop(0)
                pool.start(slot, task, next_command(task, grid))
                task.status = "running"
                write_index(args.out, grid, tasks)
            for task in tasks:
                if task.status == "running":
                    read_progress(task)
            if live:
                live.update(progress_table(tasks, grid["steps"]))
            time.sleep(args.poll)
    except BaseException as e:  # Ctrl-C, SIGTERM or an error of the supervisor's own: no orphaned run
        for task in pool.stop():
            task.status = "stopped"
        write_index(args.out, grid, tasks)
        say("stopped: rerun the same command to resume" if isinstance(e, KeyboardInterrupt)
            else f"the study stopped on {type(e).__name__}: {e}; its runs are stopped, each resumable")
        raise
    finally:
        if live:
            live.stop()
    write_index(args.out, grid, tasks)
    return tasks


def make_parser() -> argparse.ArgumentParser:
    """The study's command line."""
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--agents", nargs="+", default=list(agents.AGENTS))
    parser.add_argument("--scenes", nargs="+", default=list(SCENES))
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 of each agent and scene")
    parser.add_argument("--steps", type=int, default=500_000, help="env steps per run")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config field in every run")
    parser.add_argument("--eval-steps", type=int, default=10_000, help="env steps of each run's evaluation")
    parser.add_argument("--checkpoint-every", type=int, default=50_000, help="env steps between checkpoints")
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    parser.add_argument("--snapshots", action="store_true",
                        help="each run also writes its policies at every checkpoint (jaxocc.train --snapshots)")
    parser.add_argument("--ship", type=pathlib.Path, default=None, metavar="DIR",
                        help="copy each done run (not its checkpoint) to DIR/SCENE/AGENT/seedK")
    parser.add_argument("--overwrite", action="store_true",
                        help="let --ship replace runs in DIR of another config (refused otherwise)")
    parser.add_argument("--jobs", type=int, default=None, help="runs at once (default: this machine's cores, "
                        "or the cluster's CPUs with --ray)")
    parser.add_argument("--ray", default=None, metavar="ADDRESS", help="run on this Ray cluster ('auto': the local one)")
    parser.add_argument("--poll", type=float, default=1.0, help=argparse.SUPPRESS)
    parser.add_argument("--no-progress", action="store_true")
    return parser


def main(argv=None):
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        check_writable(args.out)
        if args.ship:
            check_writable(args.ship)
        grid = check_grid(args)
        if args.jobs is not None and args.jobs <= 0:
            raise StudyError(f"--jobs must be > 0, got {args.jobs}")
        tasks = tasks_of(args, grid)
        conflicts = ship_conflicts(tasks, grid, args.ship) if args.ship and not args.overwrite else []
        if conflicts:
            shown = "\n  ".join(conflicts[:8]) + (f"\n  ... and {len(conflicts) - 8} more" if len(conflicts) > 8 else "")
            raise StudyError(f"--ship {args.ship} would overwrite {len(conflicts)} shipped run(s) of another config:\n  "
                             f"{shown}\nship into another folder, or pass --overwrite to replace them")
        lock = FolderLock(args.out, "python -m benchmarks.study " + " ".join(sys.argv[1:] if argv is None else argv))
        lock.acquire()
        try:
            pool = RayPool(args.ray, args.jobs) if args.ray else LocalPool(args.jobs or len(os.sched_getaffinity(0)))
        except BaseException:
            lock.release()
            raise
    except (StudyError, ValueError) as e:  # FolderLockedError among them
        parser.exit(2, f"error: {e}\n")
    try:
        tasks = run_study(args, grid, pool, tasks)
    except KeyboardInterrupt:
        sys.exit(130)
    finally:
        lock.release()
    failed = [t for t in tasks if t.status == "failed"]
    print(f"{sum(t.status == 'done' for t in tasks)} of {len(tasks)} runs done, {len(failed)} failed; "
          f"index: {args.out / 'study.json'}")
    return 1 if failed else 0


if __name__ == "__main__":
    # A SIGTERM (a session's end, `kill`) stops the runs as Ctrl-C does: each resumable.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    sys.exit(main())
