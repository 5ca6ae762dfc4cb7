"""Exported policies: small standalone files with the params and the config needed to act.

    policy = jaxocc.policies.load("checkpoints/pedestrian_crossing/cqr-dqn-pi/policy-seed0.msgpack")
    action = policy.act(obs)        # jittable; obs (..., H, W, 4) -> (..., 2) = (v_f m/s, l_f m)

A file is flax msgpack (never pickle): a header (format, agent name, scenario, observation shape,
the agent's config, the action table or bounds) and the policy params. It needs no env to load.
"""
from __future__ import annotations

import dataclasses
import json
import os
import pathlib
from typing import Any, Callable, Tuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from jaxocc import agents
from jaxocc.dqn import DQN
from jaxocc.sac import SAC

FORMAT = "jaxocc-policy"
VERSION = 1


class PolicyFileError(ValueError):
    """A policy file that cannot be used: corrupt, truncated, of another format or shape."""


@dataclasses.dataclass(frozen=True)
class Policy:
    """A loaded policy: `act(obs) -> action` (deterministic, jittable)."""

    agent: str
    scenario: str
    obs_shape: Tuple[int, ...]
    params: Any
    act_fn: Callable
    meta: dict
    config: Any = None  # the agent's config (DQNConfig / SACConfig) it acts with

    def act(self, obs):
        """The env action (..., 2) for observations (..., *obs_shape)."""
        return self.act_fn(self.params, obs)

    def check_obs_shape(self, shape) -> None:
        """Raise PolicyFileError if observations of `shape` are not what this policy reads."""
        if tuple(shape) != tuple(self.obs_shape):
            raise PolicyFileError(
                f"policy {self.agent!r} reads observations of shape {tuple(self.obs_shape)}, "
                f"got {tuple(shape)}: evaluate it with the grid it was trained on"
            )


def _agent_and_template(name: str, cfg_fields: dict, obs_shape, table):
    cfg = agents.config(name, **{k: v for k, v in cfg_fields.items() if k not in agents.fixed_fields(name)})
    if agents.family(name) == "dqn":
        agent = DQN(cfg, len(table["actions"]), table["actions"])
    else:
        agent = SAC(cfg, table["low"], table["high"])
    state = jax.eval_shape(lambda: agent.init(jax.random.PRNGKey(0), jnp.zeros((1,) + tuple(obs_shape))))
    return agent, agent.policy_params(state)


def action_table(agent) -> dict:
    """What maps the agent's outputs to env actions, for the file."""
    if isinstance(agent, DQN):
        return {"actions": np.asarray(agent.action_table)}
    return {"low": np.asarray(agent.low), "high": np.asarray(agent.high)}


def export(path, name: str, agent, params, scenario: str, obs_shape, meta: dict | None = None) -> pathlib.Path:
    """Write agent `name`'s policy params to `path` (atomically); returns the path."""
    path = pathlib.Path(path)
    header = {
        "format": FORMAT, "version": VERSION, "agent": name, "scenario": scenario,
        "obs_shape": list(obs_shape), "config": dataclasses.asdict(agent.cfg), "meta": meta or {},
    }
    payload = {
        "header": json.dumps(header),
        "table": action_table(agent),
        "params": serialization.to_state_dict(jax.device_get(params)),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_bytes(serialization.msgpack_serialize(payload))
    os.replace(tmp, path)
    return path


def load(path) -> Policy:
    """The policy in file `path`; raises PolicyFileError if it is missing, corrupt or not a policy."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise PolicyFileError(f"no policy file at {path}")
    try:
        payload = serialization.msgpack_restore(path.read_bytes())
        header = json.loads(payload["header"])
    except Exception as e:  # msgpack raises several types on truncated or foreign bytes
        raise PolicyFileError(f"{path} is not a readable jaxocc policy (truncated or corrupt?): {e}") from e
    if header.get("format") != FORMAT or header.get("version") != VERSION:
        raise PolicyFileError(f"{path} is not a {FORMAT} v{VERSION} file (got {header.get('format')!r})")
    name = header["agent"]
    agent, template = _agent_and_template(name, header["config"], header["obs_shape"], payload["table"])
    params = serialization.from_state_dict(template, payload["params"])
    for want, got in zip(jax.tree.leaves(template), jax.tree.leaves(params)):
        if tuple(want.shape) != tuple(np.shape(got)):
            raise PolicyFileError(f"{path}: params of shape {np.shape(got)} where {name!r} has {want.shape}")
    params = jax.tree.map(jnp.asarray, params)
    return Policy(agent=name, scenario=header["scenario"], obs_shape=tuple(header["obs_shape"]),
                  params=params, act_fn=jax.jit(agent.act), meta=header["meta"], config=agent.cfg)
