"""Checkpoints: the whole train state of a run's seeds in one flax msgpack file, to resume from."""
from __future__ import annotations

import json
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from jaxocc.files import atomic_write
from jaxocc.training.config import RunConfig

CHECKPOINT_FORMAT = "jaxocc-checkpoint"
CHECKPOINT_VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed: corrupt, truncated, or of another config."""


def save_checkpoint(path: pathlib.Path, cfg: RunConfig, ts, chunks_done: int) -> None:
    """Write the whole train state of all seeds to `path`, atomically (`atomic_write`)."""
    leaves = [np.asarray(x) for x in jax.device_get(jax.tree.leaves(ts))]
    payload = {
        "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
        "config": json.dumps(cfg.to_json(), sort_keys=True), "chunks_done": chunks_done,
        "leaves": {str(i): x for i, x in enumerate(leaves)},
    }
    atomic_write(path, serialization.msgpack_serialize(payload))


def _config_difference(saved: dict, current: dict) -> str:
    saved = {**saved, **saved.pop("settings", {})}  # name the setting that differs
    current = {**current, **current.pop("settings", {})}
    diffs = [f"{k}: checkpoint {saved.get(k)!r}, now {current.get(k)!r}"
             for k in sorted(set(saved) | set(current)) if saved.get(k) != current.get(k)]
    return "; ".join(diffs)


def load_checkpoint(path: pathlib.Path, run):
    """(train state, chunks done) from `path` for `run` (a `jaxocc.training.run.Run`); raises
    CheckpointError with the reason."""
    try:
        payload = serialization.msgpack_restore(path.read_bytes())
        saved = json.loads(payload["config"])
        leaves = payload["leaves"]
    except Exception as e:
        raise CheckpointError(
            f"checkpoint {path} is truncated or corrupt ({type(e).__name__}: {e}); "
            "delete it to start over, or restore a good copy"
        ) from e
    if payload.get("format") != CHECKPOINT_FORMAT or payload.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(f"{path} is not a {CHECKPOINT_FORMAT} v{CHECKPOINT_VERSION} file")
    current = run.cfg.to_json()
    # A resumed run may ask for more steps than the checkpointed one; everything else must match.
    saved_cmp, current_cmp = dict(saved, steps=None), dict(current, steps=None)
    if saved_cmp != current_cmp:
        raise CheckpointError(
            f"--resume into a different config: {_config_difference(saved_cmp, current_cmp)}. "
            "Resume with the checkpoint's settings, or train into another --out"
        )
    template = run.template()
    flat, treedef = jax.tree.flatten(template)
    if len(leaves) != len(flat):
        raise CheckpointError(f"{path} holds {len(leaves)} arrays where this run has {len(flat)}")
    restored = []
    for i, want in enumerate(flat):
        got = leaves[str(i)]
        if tuple(got.shape) != tuple(want.shape) or got.dtype != want.dtype:
            raise CheckpointError(f"{path}: array {i} is {got.dtype}{list(got.shape)}, "
                                  f"this run needs {want.dtype}{list(want.shape)}")
        restored.append(jnp.asarray(got))
    return run.place(jax.tree.unflatten(treedef, restored)), int(payload["chunks_done"])
