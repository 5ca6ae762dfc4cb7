"""Checkpoints: the whole train state of a run's seeds in one flax msgpack file, to resume from."""
from __future__ import annotations

import json
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from jaxocc.files import atomic_write
from jaxocc.training import config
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
        "loop": json.dumps(config.loop_dict(cfg.loop_config()), sort_keys=True),
        "leaves": {str(i): x for i, x in enumerate(leaves)},
    }
    atomic_write(path, serialization.msgpack_serialize(payload))


def load_checkpoint(path: pathlib.Path, run):
    """(train state, chunks done) from `path` for `run` (a `jaxocc.training.run.Run`); raises
    CheckpointError with the reason (corrupt, of another config, or holding NaN or inf)."""
    try:
        payload = serialization.msgpack_restore(path.read_bytes())
    except Exception as e:
        raise CheckpointError(
            f"checkpoint {path} is truncated or corrupt ({type(e).__name__}: {e}); "
            "delete it to start over, or restore a good copy"
        ) from e
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT \
            or payload.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(f"{path} is not a {CHECKPOINT_FORMAT} v{CHECKPOINT_VERSION} file")
    missing = [k for k in ("config", "leaves", "chunks_done") if k not in payload]
    if missing:
        raise CheckpointError(f"checkpoint {path} has no {', '.join(missing)}: delete it to start over")
    try:
        saved = json.loads(payload["config"])
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"checkpoint {path}: its config is not JSON ({e}); delete it to start over") from e
    leaves = payload["leaves"]
    if not isinstance(saved, dict) or not isinstance(leaves, dict) or not isinstance(payload["chunks_done"], int):
        raise CheckpointError(f"checkpoint {path}: its config, arrays or chunk count are malformed; "
                              "delete it to start over")
    try:  # the LoopConfig it trained with: recorded since 0.5.0, before then the defaults of the time
        saved_run = config.resolved(saved, json.loads(payload["loop"]) if "loop" in payload else None)
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"checkpoint {path}: its config or loop record is malformed ({e}); "
                              "delete it to start over") from e
    # A resumed run may ask for more steps than the checkpointed one; everything else must match.
    saved_cmp, current_cmp = dict(saved_run, steps=None), dict(run.cfg.record(), steps=None)
    if saved_cmp != current_cmp:
        raise CheckpointError(
            f"--resume into a different config: {config.difference(saved_cmp, current_cmp, 'checkpoint')}. "
            "Resume with the checkpoint's settings (--set NAME=VALUE for each), or train into another --out"
        )
    template = run.template()
    flat, treedef = jax.tree.flatten(template)
    if len(leaves) != len(flat):
        raise CheckpointError(f"{path} holds {len(leaves)} arrays where this run has {len(flat)}")
    names = [jax.tree_util.keystr(k) for k, _ in jax.tree_util.tree_flatten_with_path(template)[0]]
    restored = []
    for i, want in enumerate(flat):
        got = leaves.get(str(i))
        if not hasattr(got, "shape"):
            raise CheckpointError(f"{path}: array {i} is missing or not an array; delete it to start over")
        if tuple(got.shape) != tuple(want.shape) or got.dtype != want.dtype:
            raise CheckpointError(f"{path}: array {i} is {got.dtype}{list(got.shape)}, "
                                  f"this run needs {want.dtype}{list(want.shape)}")
        if np.issubdtype(got.dtype, np.floating) and not np.all(np.isfinite(got)):
            raise CheckpointError(f"{path} holds NaN or inf in array {i} (the train state's {names[i]}): it cannot "
                                  "be resumed; delete it to start over, or restore a good copy")
        restored.append(jnp.asarray(got))
    return run.place(jax.tree.unflatten(treedef, restored)), int(payload["chunks_done"])
