"""Train one of the paper's agents on a scene, seeds vmapped, resumable.

    python -m jaxocc.train --agent cqr-sac-pi --scenario pedestrian_crossing --steps 500000 \\
        --seeds 8 --out runs/NAME [--resume] [--set lr=1e-4 --set updates_per_step=2]

`--steps` env steps per seed, with the curriculum (difficulty 1 + steps // 50k, up to 5). Seeds
run as one compiled program (`jax.vmap`), sharded over `jax.devices()` when they divide evenly.
The Python loop between compiled chunks only logs and checkpoints. OUT receives:

- run.json: the run's config, the LoopConfig it trains with ("loop") and the command;
- metrics.jsonl: one line per seed per chunk (env steps, "seed": the seed's index i, whose training
  seed is cfg.seed + i, episodes, mean return, collision rate, mean speed, difficulty, mean loss,
  env-steps/s);
- checkpoint.msgpack: everything to continue (config and loop, params, optimiser states, replay buffer,
  RNG keys, step count), every --checkpoint-every env steps, written atomically;
- policy-seed{i}.msgpack: the final deterministic policies (`jaxocc.agents.policies.load`);
- with `--snapshots`, snapshots/policy-seed{i}-{env_steps}.msgpack: the deterministic policies at
  every checkpoint (for learning curves of the greedy policy, `benchmarks.update_ratio`).
"""
from __future__ import annotations

import json
import math
import pathlib
import time

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from jaxocc import agents
from jaxocc.agents import policies
from jaxocc.files import FolderLock, atomic_write, check_writable
from jaxocc.sim import gymnax_env
from jaxocc.sim.env import make
from jaxocc.training.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from jaxocc.training.config import RunConfig, loop_dict, scene_params, split_run_settings
from jaxocc.training.loop import Loop


class TrainingError(RuntimeError):
    """Training cannot go on (a non-finite loss)."""


class Run:
    """The compiled pieces of a run: env, agent, loop, init and the chunk function."""

    def __init__(self, cfg: RunConfig):
        self.cfg = cfg.validate()
        if gymnax_env.is_gymnax(cfg.scenario):
            self.env, self.env_params = gymnax_env.make(cfg.scenario)
        else:
            self.env = make(cfg.scenario)
            self.env_params = self.env.training_params(difficulty=1)  # the pedestrians' variety on
        _, scene_fields, agent_fields = split_run_settings(dict(cfg.settings))
        if not gymnax_env.is_gymnax(cfg.scenario):
            self.env_params = scene_params(self.env, self.env_params, scene_fields)
        self.agent = agents.make(cfg.agent, self.env, self.env_params, **agent_fields)
        self.loop = Loop(self.env, self.env_params, self.agent, cfg.loop_config())
        self.obs_shape = self.env.observation_space(self.env_params).shape
        self.steps_per_chunk = cfg.steps_per_chunk
        self.n_chunks = cfg.steps_trained // cfg.steps_per_chunk
        self.checkpoint_chunks = max(1, cfg.checkpoint_every // self.steps_per_chunk)
        devices = jax.devices()
        self.sharding = None
        if len(devices) > 1 and cfg.seeds % len(devices) == 0:
            self.sharding = NamedSharding(Mesh(np.array(devices), ("seed",)), PartitionSpec("seed"))
        # Seeds are a vmap; one seed runs unbatched with a leading axis of 1 added (the vmap of a
        # single seed measured 1.5x slower on CPU: XLA batches every matmul over the seed axis).
        if cfg.seeds == 1:
            def add_axis(tree):
                return jax.tree.map(lambda x: x[None], tree)

            def init(keys):
                return add_axis(self.loop.init(keys[0]))

            def chunk(ts, n):
                return add_axis(self.loop.train_chunk(jax.tree.map(lambda x: x[0], ts), n))
        else:
            init, chunk = jax.vmap(self.loop.init), jax.vmap(self.loop.train_chunk, in_axes=(0, None))
        self._init = jax.jit(init)
        # The train state is donated: without it, XLA copies the whole replay buffer every chunk.
        self._chunk = jax.jit(chunk, static_argnums=1, donate_argnums=0)

    def keys(self):
        return jax.random.split(jax.random.PRNGKey(self.cfg.seed), self.cfg.seeds)

    def place(self, ts):
        return ts if self.sharding is None else jax.device_put(ts, self.sharding)

    def init(self):
        return self.place(self._init(self.keys()))

    def template(self):
        return jax.eval_shape(self._init, self.keys())

    def train_chunk(self, ts):
        return self._chunk(ts, self.cfg.chunk)


# ------------------------------------------------------------------------- metrics
def chunk_records(run: Run, metrics, env_steps: int, seconds: float) -> list[dict]:
    """One JSON record per seed from a chunk's metrics (leading seed axis)."""
    m = jax.device_get(metrics)
    steps = run.steps_per_chunk
    updates = run.cfg.chunk * run.loop.cfg.updates_per_step
    out = []
    for i in range(run.cfg.seeds):
        eps = int(m["episodes"][i])
        loss = float(m["loss_sum"][i]) / updates
        out.append({
            "env_steps": env_steps, "seed": i, "episodes": eps,
            "mean_return": float(m["return_sum"][i]) / eps if eps else None,
            "collision_rate": float(m["collisions"][i]) / eps if eps else None,
            "mean_speed": float(m["speed_sum"][i]) / steps,
            "difficulty": int(m["difficulty"][i]),
            "loss": loss if math.isfinite(loss) else None,
            "loss_finite": bool(m["loss_finite"][i]),
            "env_steps_per_s": run.cfg.seeds * steps / seconds,
        })
    return out


def _keep_metrics_until(path: pathlib.Path, env_steps: int) -> None:
    """Drop metric lines after the checkpoint being resumed (they will be produced again)."""
    if not path.exists():
        return
    kept = [line for line in path.read_text().splitlines()
            if line.strip() and json.loads(line)["env_steps"] <= env_steps]
    atomic_write(path, "".join(line + "\n" for line in kept))


def read_metrics(run) -> list[dict]:
    """The records of a run folder's metrics.jsonl (one dict per seed per chunk), in file order."""
    path = pathlib.Path(run) / "metrics.jsonl"
    if not path.is_file():
        raise ValueError(f"{run} has no metrics.jsonl: pass a training run's folder (one that "
                         "`python -m jaxocc.train --out` wrote, e.g. checkpoints/curved_road/qr-dqn/seed0)")
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


class _Progress:
    """A rich progress bar with env-steps/s, mean return, collision rate and difficulty."""

    def __init__(self, enabled: bool, total: int, done: int):
        self.bar = None
        if enabled:
            self.bar = Progress(TextColumn("env steps"), BarColumn(), MofNCompleteColumn(),
                                TimeRemainingColumn(), TextColumn("{task.fields[info]}"))
            self.task = self.bar.add_task("train", total=total, completed=done, info="compiling")
            self.bar.start()

    def update(self, done: int, records: list[dict]):
        if self.bar is None:
            return
        rets = [r["mean_return"] for r in records if r["mean_return"] is not None]
        colls = [r["collision_rate"] for r in records if r["collision_rate"] is not None]
        info = (f"{records[0]['env_steps_per_s']:,.0f} steps/s | return "
                f"{np.mean(rets) if rets else float('nan'):.1f} | collisions "
                f"{100 * np.mean(colls) if colls else float('nan'):.1f}% | difficulty {records[0]['difficulty']}")
        self.bar.update(self.task, completed=done, info=info)

    def close(self):
        if self.bar is not None:
            self.bar.stop()


# ------------------------------------------------------------------------- the run
def train(cfg: RunConfig, out, resume: bool = False, progress: bool = True, command: str = "",
          stop_after_chunks: int | None = None, snapshots: bool = False):
    """Run (or resume) training into directory `out`; returns the final train state.

    snapshots also exports the policies at every checkpoint into OUT/snapshots (they do not change
    the training). stop_after_chunks stops early after that many chunks of this call, as a kill would (for tests).
    Holds OUT's lock (`jaxocc.files.FolderLock`) throughout: a second writer to OUT is refused.
    """
    out = check_writable(out)
    with FolderLock(out, command or f"jaxocc.training.run.train({cfg.agent}, {cfg.scenario})"):
        return _train(cfg, out, resume, progress, command, stop_after_chunks, snapshots)


def export_policies(run: Run, ts, out: pathlib.Path, name: str, env_steps: int, command: str) -> None:
    """Write each seed's deterministic policy to OUT/NAME.format(i=seed index)."""
    cfg = run.cfg
    for i in range(cfg.seeds):
        params = jax.tree.map(lambda x: x[i], run.agent.policy_params(ts.agent))
        policies.export(out / name.format(i=i), cfg.agent, run.agent, params, cfg.scenario, run.obs_shape,
                        meta={"env_steps": env_steps, "seed": cfg.seed, "seed_index": i, "command": command})


def _train(cfg: RunConfig, out: pathlib.Path, resume: bool, progress: bool, command: str,
           stop_after_chunks: int | None, snapshots: bool):
    """`train`'s body, run while it holds OUT's lock."""
    run = Run(cfg)
    ckpt = out / "checkpoint.msgpack"
    metrics_path = out / "metrics.jsonl"
    if resume:
        if not ckpt.exists():
            raise CheckpointError(f"--resume: no checkpoint at {ckpt}")
        ts, done = load_checkpoint(ckpt, run)
        _keep_metrics_until(metrics_path, done * run.steps_per_chunk)
    else:
        if ckpt.exists() or metrics_path.exists():
            raise FileExistsError(f"{out} already holds a run; pass --resume to continue it, or choose another --out")
        out.mkdir(parents=True, exist_ok=True)
        ts, done = run.init(), 0
        (out / "run.json").write_text(json.dumps({"config": cfg.to_json(), "loop": loop_dict(run.loop.cfg),
                                                  "command": command}, indent=2))
    bar = _Progress(progress, run.n_chunks * run.steps_per_chunk, done * run.steps_per_chunk)
    calls = 0
    try:
        while done < run.n_chunks:
            start = time.perf_counter()
            new_ts, metrics = run.train_chunk(ts)
            jax.block_until_ready(metrics)
            records = chunk_records(run, metrics, (done + 1) * run.steps_per_chunk, time.perf_counter() - start)
            with metrics_path.open("a") as f:
                f.writelines(json.dumps(r) + "\n" for r in records)
            bad = [r["seed"] for r in records if not r["loss_finite"]]
            if bad:
                last = (ckpt, done * run.steps_per_chunk) if ckpt.exists() else ("none", 0)
                raise TrainingError(
                    f"the loss became NaN or inf in the chunk ending at env step {records[0]['env_steps']} "
                    f"(seeds {bad}); stopped. The last good checkpoint ({last[0]}) is kept. "
                    "Lower the learning rate (--set lr=...) or check the rewards."
                )
            ts, done, calls = new_ts, done + 1, calls + 1
            bar.update(done * run.steps_per_chunk, records)
            if done % run.checkpoint_chunks == 0 or done == run.n_chunks:
                save_checkpoint(ckpt, cfg, ts, done)
                if snapshots:
                    (out / "snapshots").mkdir(exist_ok=True)
                    export_policies(run, ts, out, f"snapshots/policy-seed{{i}}-{done * run.steps_per_chunk}.msgpack",
                                    done * run.steps_per_chunk, command)
            if stop_after_chunks is not None and calls >= stop_after_chunks:
                return ts
    finally:
        bar.close()
    export_policies(run, ts, out, "policy-seed{i}.msgpack", done * run.steps_per_chunk, command)
    return ts
