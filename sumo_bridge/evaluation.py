"""Evaluate policies in SUMO over worker processes, one SUMO each, with per-episode JSONL output.

An `Episode` names a policy (a planner or an exported policy file), a scene, a difficulty, a seed
and an episode index; its scene is drawn by the JAX env from `episode_key(seed, episode)`, so the
same episode can be replayed in the JAX simulator (`jax_episodes`) for a paired comparison.

`run` hands episodes to worker processes (each kept to the policies it has compiled) and appends
each finished episode's record to a JSONL file as it arrives. A rerun with the same file skips
the episodes already there, so a killed run resumes without redoing or losing one. A worker that dies (SUMO crashed or was killed) is
replaced and its episode rerun; a SUMO error inside a worker restarts that worker's SUMO and
reruns the episode. Either way every episode is counted once.
"""
from __future__ import annotations

import ast
import collections
import dataclasses
import functools
import hashlib
import importlib.metadata
import io
import json
import multiprocessing as mp
import os
import pathlib
import re
import signal
import tokenize
import traceback
from multiprocessing.connection import wait
from typing import Callable, Iterable

import jax
import jax.numpy as jnp
import numpy as np

from jaxocc.agents.policies import policy_for
from jaxocc.sim import rollout
from jaxocc.sim.env import make
from sumo_bridge.env import SumoEnv, SumoError

MAX_TRIES = 3  # runs of one episode (after crashes) before the evaluation gives up


@dataclasses.dataclass(frozen=True)
class Episode:
    """One episode to evaluate. `name` labels the policy in results (e.g. "aware", "qr-dqn")."""

    name: str
    policy: str  # a planner name or the path of an exported policy
    scene: str
    difficulty: int
    seed: int
    episode: int
    digest: str = ""  # the policy file's SHA-256 ("" for a planner): a changed file is run again
    fingerprint: str = ""  # `fingerprint(scene, difficulty)`: a changed simulator or harness is run again

    @property
    def key(self) -> tuple:
        return (self.name, self.policy, self.digest, self.scene, self.difficulty, self.seed, self.episode,
                self.fingerprint)


# The code a record depends on besides its policy file: the simulator (scenes, actors, OGM,
# reward), the agents' code (how a policy file acts) and the SUMO harness.
FINGERPRINTED = ("jaxocc/sim", "jaxocc/agents", "sumo_bridge")
ROOT = pathlib.Path(__file__).resolve().parents[1]


def jaxocc_version() -> str:
    """The version in the checkout's pyproject.toml (what the code is, even under an editable
    install whose metadata is older), else the installed package's, else "unknown" (source
    that is neither a checkout nor installed)."""
    found = re.search(r'^version = "([^"]+)"', (ROOT / "pyproject.toml").read_text(), re.M) \
        if (ROOT / "pyproject.toml").is_file() else None
    if found:
        return found.group(1)
    try:
        return importlib.metadata.version("jaxocc")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def code_of(source: str) -> str:
    """What a module's source does, without its comments and docstrings: the source with every
    comment and docstring cut out, trailing blanks and the lines left empty dropped (indentation
    and everything else kept, as written), so an edit of the words alone keeps a record's
    fingerprint and the result does not depend on the Python version reading it."""
    raw = source.encode()
    starts = [0]
    for line in source.splitlines(keepends=True):
        starts.append(starts[-1] + len(line.encode()))
    lines = source.splitlines(keepends=True)

    def offset(row, col, in_bytes):  # (1-based row, col) -> a byte offset into `raw`
        return starts[row - 1] + (col if in_bytes else len(lines[row - 1][:col].encode()))

    cuts = [(offset(*t.start, False), offset(*t.end, False))
            for t in tokenize.generate_tokens(io.StringIO(source).readline) if t.type == tokenize.COMMENT]
    for node in ast.walk(ast.parse(source)):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            doc = body[0]  # ast's columns are UTF-8 byte offsets
            cuts.append((offset(doc.lineno, doc.col_offset, True), offset(doc.end_lineno, doc.end_col_offset, True)))
    kept, at = [], 0
    for a, b in sorted(cuts):
        kept.append(raw[at:a])
        at = max(at, b)
    kept.append(raw[at:])
    text = b"".join(kept).decode()
    return "\n".join(line.rstrip() for line in text.splitlines() if line.strip())


@functools.lru_cache(maxsize=None)
def fingerprint(scene: str, difficulty: int) -> str:
    """What made a record besides its policy file, as 16 hex digits of a SHA-256: the jaxocc
    version, the code of the simulator, the agents and the SUMO harness (`FINGERPRINTED`, each
    module's `code_of`: comments and docstrings do not count), the
    scene's EnvParams at `difficulty` (layout, grid, dynamics, rules) and the SUMO version
    (the eclipse-sumo and libsumo packages). A change of any of them gives new episodes."""
    h = hashlib.sha256()
    h.update(f"jaxocc=={jaxocc_version()}\n".encode())
    for dist in ("eclipse-sumo", "libsumo"):
        try:
            version = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            version = "not installed"
        h.update(f"{dist}=={version}\n".encode())
    for folder in FINGERPRINTED:
        for path in sorted((ROOT / folder).rglob("*.py")):
            h.update(path.relative_to(ROOT).as_posix().encode() + b"\0" + code_of(path.read_text()).encode() + b"\0")
    params = make(scene).make_params(difficulty=difficulty)
    h.update(repr(jax.tree.map(np.asarray, params)).encode())
    return h.hexdigest()[:16]


class EvaluationError(RuntimeError):
    """An episode could not be evaluated (after restarts), or a policy could not be loaded."""


def episode_key(seed: int, episode: int):
    """The PRNG key of episode `episode` under `seed` (the JAX env samples the scene from it)."""
    return jax.random.fold_in(jax.random.PRNGKey(seed), episode)


def sumo_seed(seed: int, episode: int) -> int:
    """SUMO's own --seed for an episode."""
    return (seed * 1_000_003 + episode) % (2 ** 31 - 1)


def load_policy(policy: str, env, params) -> Callable:
    """A jitted single-observation act(obs) -> action for a planner name or a policy file."""
    act = policy_for(policy, env, params)
    return jax.jit(lambda obs: act(obs[None])[0])


def record(ep: Episode, rewards, speeds, accels, info: dict, sumo_collision=None, offsets=None) -> dict:
    """The JSONL record of one finished episode (speeds m/s, accels m/s^2, offsets: the ego's
    lateral offset from the lane centre, m, at the end of each step)."""
    out = {"name": ep.name, "policy": ep.policy, "policy_sha256": ep.digest, "fingerprint": ep.fingerprint,
           "scene": ep.scene, "difficulty": ep.difficulty, "seed": ep.seed, "episode": ep.episode,
           "return": float(np.sum(rewards)), "length": len(rewards),
           "collision": bool(info["collision"]), "success": bool(info["success"]),
           "truncated": bool(info["truncated"]), "rewards": [float(r) for r in rewards],
           "speeds": [float(v) for v in speeds], "accels": [float(a) for a in accels]}
    if offsets is not None:
        out["offsets"] = [float(x) for x in offsets]
    if sumo_collision is not None:
        out["sumo_collision"] = bool(sumo_collision)
    return out


def run_sumo_episode(env, act, ep: Episode) -> dict:
    """Drive one episode of `act` in SumoEnv `env`; its record."""
    obs, _ = env.reset(seed=sumo_seed(ep.seed, ep.episode), key=episode_key(ep.seed, ep.episode))
    rewards, speeds, accels, offsets, sumo_collision = [], [], [], [], False
    while True:
        action = np.asarray(jax.device_get(act(obs)))
        obs, r, terminated, truncated, info = env.step(action)
        rewards.append(r)
        speeds.append(info["speed"])
        accels.append(info["accel"])
        offsets.append(info["lateral_offset"])
        sumo_collision |= info["sumo_collision"]
        if terminated or truncated:
            return record(ep, rewards, speeds, accels, info, sumo_collision, offsets)


def jax_episodes(episodes: list, policy: str | None = None, variety: bool = False) -> list:
    """The same episodes (one policy, one scene, one difficulty) in the JAX simulator: records.
    A paired replay replays SUMO's own episode, so the pedestrians' variety is off; `variety`
    turns it on (the training params' `Env.training_params`): the same scenes with the
    pedestrians varied, for the gap against a varied JAX walk."""
    if not episodes:
        return []
    first = episodes[0]
    env = make(first.scene)
    params = (env.training_params if variety else env.make_params)(difficulty=first.difficulty)
    act = jax.vmap(load_policy(policy or first.policy, env, params))
    keys = jnp.stack([episode_key(e.seed, e.episode) for e in episodes])
    # Each env's first episode is the episode reset from its key; max_steps steps hold it whole.
    recorder = rollout.fields("speed", "accel", "lateral_offset", "collision", "success")
    logs = jax.device_get(rollout.stepwise(env, params, lambda obs, _: act(obs), keys, jax.random.PRNGKey(0),
                                           int(params.max_steps), recorder)[1])
    out = []
    for i, ep in enumerate(episodes):
        n = int(np.argmax(logs["done"][:, i])) + 1
        last = {k: logs[k][n - 1, i] for k in ("collision", "success", "truncated")}
        out.append(record(ep, logs["reward"][:n, i], logs["speed"][:n, i], logs["accel"][:n, i], last,
                          offsets=logs["lateral_offset"][:n, i]))
    return out


# The fields of a record and their types (a record may have more: offsets, sumo_collision, ...).
RECORD_FIELDS = {"name": str, "policy": str, "scene": str, "difficulty": int, "seed": int, "episode": int,
                 "return": (int, float), "length": int, "collision": bool, "success": bool, "truncated": bool,
                 "rewards": list, "speeds": list, "accels": list}


class RecordsError(ValueError):
    """A records file holds a line that is not a record (corrupt, or written by something else)."""


def check_record(rec, where: str) -> dict:
    """`rec` if it is an episode record (`RECORD_FIELDS`, per-step lists of its length), else
    RecordsError naming `where` and the first thing wrong."""
    if not isinstance(rec, dict):
        raise RecordsError(f"{where} is not a record (a JSON {type(rec).__name__}, not an object)")
    for field, kind in RECORD_FIELDS.items():
        if field not in rec:
            raise RecordsError(f"{where} is not a record: it has no {field!r}")
        if not isinstance(rec[field], kind) or (kind is int and isinstance(rec[field], bool)):
            raise RecordsError(f"{where} is not a record: {field!r} is {rec[field]!r}")
    for field in ("rewards", "speeds", "accels"):
        if len(rec[field]) != rec["length"]:
            raise RecordsError(f"{where} is not a record: {len(rec[field])} {field} for length {rec['length']}")
    return rec


def read_records(path) -> list:
    """The records of a JSONL file. A torn last line (no newline: a writer killed mid-line) is
    dropped; any other line that is not a record raises RecordsError with its line number and
    what to do, so no reader counts around it without a word."""
    path = pathlib.Path(path)
    if not path.is_file():
        return []
    data = path.read_bytes()
    lines = data.split(b"\n")
    whole = lines[:-1]  # the part after the last newline is torn (or empty)
    out = []
    for number, line in enumerate(whole, start=1):
        if not line.strip():
            continue
        where = f"{path} line {number}"
        try:
            rec = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise RecordsError(f"{where} is not JSON ({e}): delete or repair that line (its episode is then run "
                               "again), or choose another output folder") from None
        try:
            out.append(check_record(rec, where))
        except RecordsError as e:
            raise RecordsError(f"{e}: delete or repair that line (its episode is then run again), or choose "
                               "another output folder") from None
    return out


def _drop_torn_tail(path: pathlib.Path) -> None:
    """Cut a last line without its newline (a writer killed mid-line), so appends stay whole lines."""
    if not path.is_file():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with path.open("r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def record_key(rec: dict) -> tuple:
    """The `Episode.key` of a record (records older than the fingerprint have "")."""
    return (rec["name"], rec["policy"], rec.get("policy_sha256", ""), rec["scene"], rec["difficulty"], rec["seed"],
            rec["episode"], rec.get("fingerprint", ""))


# ---------------------------------------------------------------------------------- workers
def _worker(conn, cache) -> None:
    """A worker process: receives Episodes, answers ("ok", record) or ("error", message). Ctrl-C
    and SIGTERM are the parent's to handle (it closes the pool); a worker whose parent is gone
    (its pipe closed) ends quietly."""
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    envs = {}
    try:
        _serve(conn, cache, envs)
    except (EOFError, OSError):  # BrokenPipeError included: the parent is gone
        pass
    finally:
        for env in envs.values():
            env.close()


def _serve(conn, cache, envs: dict) -> None:
    """The worker's loop: `envs` holds its one SumoEnv (closed by the caller)."""
    acts = {}
    while True:
        ep = conn.recv()
        if ep is None:
            break
        try:
            scene = (ep.scene, ep.difficulty)
            if scene not in envs:
                for other in envs.values():
                    other.close()
                envs.clear()
                envs[scene] = SumoEnv(ep.scene, difficulty=ep.difficulty, cache=cache)
            env = envs[scene]
            if (ep.policy, scene) not in acts:
                jax_env = make(ep.scene)
                acts[(ep.policy, scene)] = load_policy(ep.policy, jax_env, jax_env.make_params(difficulty=ep.difficulty))
            for attempt in range(MAX_TRIES):
                try:
                    rec = run_sumo_episode(env, acts[(ep.policy, scene)], ep)
                    break
                except SumoError:
                    env.close()  # restart this worker's SUMO and rerun the episode
                    if attempt == MAX_TRIES - 1:
                        raise
            conn.send(("ok", rec))
        except Exception as e:
            conn.send(("error", f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}"))


class Pool:
    """Worker processes (spawned: no forked JAX state), each running one SUMO."""

    def __init__(self, workers: int, cache=None):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.ctx = mp.get_context("spawn")
        self.cache = cache
        self.workers = [self._start() for _ in range(workers)]
        self.busy: dict = {}  # worker index -> (Episode, tries)
        self.last: dict = {}  # worker index -> the policy_key of the last episode it was given

    def _start(self):
        parent, child = self.ctx.Pipe()
        proc = self.ctx.Process(target=_worker, args=(child, self.cache), daemon=True)
        proc.start()
        child.close()
        return proc, parent

    def pids(self) -> list:
        return [p.pid for p, _ in self.workers]

    def busy_pids(self) -> list:
        return [self.workers[i][0].pid for i in self.busy]

    def close(self) -> None:
        for proc, conn in self.workers:
            try:
                conn.send(None)
            except (OSError, BrokenPipeError):
                pass
        for proc, _ in self.workers:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.kill()

    def run(self, episodes: Iterable[Episode], on_record: Callable[[dict, "Pool"], None]) -> None:
        """Evaluate `episodes`, calling on_record(record, pool) for each as it finishes. A free
        worker is given an episode by `next_episode` (it keeps to the policy it has compiled)."""
        todo = by_policy(episodes)
        while todo or self.busy:
            for i in range(len(self.workers)):
                if i not in self.busy and todo:
                    if not self.workers[i][0].is_alive():
                        self.workers[i] = self._start()
                        self.last.pop(i, None)
                    ep, tries = next_episode(todo, self.last, i)
                    self.workers[i][1].send(ep)
                    self.busy[i] = (ep, tries)
                    self.last[i] = policy_key(ep)
            conns = {self.workers[i][1]: i for i in self.busy}
            sentinels = {self.workers[i][0].sentinel: i for i in self.busy}
            for ready in wait(list(conns) + list(sentinels)):
                i = conns.get(ready, sentinels.get(ready))
                if i not in self.busy:
                    continue
                ep, tries = self.busy[i]
                message = None
                if ready in conns:
                    try:
                        message = ready.recv()
                    except (EOFError, OSError):
                        message = None
                if message is None:  # the worker died mid-episode: replace it, rerun the episode
                    del self.busy[i]
                    self.workers[i][0].join(timeout=5)
                    self.workers[i] = self._start()
                    self.last.pop(i, None)
                    if tries + 1 >= MAX_TRIES:
                        raise EvaluationError(f"episode {ep.key} killed its SUMO worker {MAX_TRIES} times")
                    todo.setdefault(policy_key(ep), collections.deque()).appendleft((ep, tries + 1))
                    continue
                del self.busy[i]
                status, payload = message
                if status == "error":
                    raise EvaluationError(f"episode {ep.key} failed in SUMO: {payload}")
                on_record(payload, self)


def policy_key(ep: Episode) -> tuple:
    """What a worker compiles and keeps for an episode: its policy in its scene and difficulty."""
    return (ep.policy, ep.digest, ep.scene, ep.difficulty)


def by_policy(episodes: Iterable[Episode]) -> dict:
    """{policy_key: deque of (Episode, tries=0)}, in the order given: the queue `next_episode` takes from."""
    todo: dict = {}
    for ep in episodes:
        todo.setdefault(policy_key(ep), collections.deque()).append((ep, 0))
    return todo


def next_episode(todo: dict, last: dict, worker: int):
    """Take the next (Episode, tries) for free `worker` from `todo` ({policy_key: deque}, emptied
    groups removed): from the policy it ran last if any is left, else from the first policy no
    other worker ran last, else from the first left. So each worker compiles about its share of
    the policies instead of every one of them."""
    others = {k for w, k in last.items() if w != worker}
    mine = last.get(worker)
    key = mine if mine in todo else next((k for k in todo if k not in others), next(iter(todo)))
    item = todo[key].popleft()
    if not todo[key]:
        del todo[key]
    return item


def run(episodes: list, out, workers: int = 2, cache=None, on_record=None) -> list:
    """Evaluate `episodes` in SUMO, appending records to JSONL `out`; all records of `episodes`.

    Episodes already in `out` are not rerun. on_record(record, pool) is called after each new
    record is written (a progress bar, or a test that kills a worker).
    """
    out = pathlib.Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    _drop_torn_tail(out)
    have = {record_key(r): r for r in read_records(out)}
    todo = [ep for ep in episodes if ep.key not in have]
    if todo:
        pool = Pool(min(workers, len(todo)), cache)
        try:
            with out.open("a") as f:
                def write(rec, pool):
                    f.write(json.dumps(rec) + "\n")
                    f.flush()
                    os.fsync(f.fileno())
                    have[record_key(rec)] = rec
                    if on_record is not None:
                        on_record(rec, pool)

                pool.run(todo, write)
        finally:
            pool.close()
    return [have[ep.key] for ep in episodes]


def log_of(records: list) -> dict:
    """A jaxocc.evaluation.metrics log (T, 1) of complete episodes, for `metrics.summarise`."""
    cols = {k: [] for k in ("reward", "done", "collision", "success", "truncated", "speed", "accel")}
    for rec in records:
        n = rec["length"]
        end = np.arange(n) == n - 1
        cols["reward"] += rec["rewards"]
        cols["speed"] += rec["speeds"]
        cols["accel"] += rec["accels"]
        cols["done"] += list(end)
        for k in ("collision", "success", "truncated"):
            cols[k] += list(end & rec[k])
    return {k: np.asarray(v)[:, None] for k, v in cols.items()}
