"""Exported policies: small standalone files with the params and the config needed to act.

    policy = jaxocc.agents.policies.load("checkpoints/pedestrian_crossing/cqr-dqn-pi/policy-seed0.msgpack")
    action = policy.act(obs)        # jittable; obs (..., H, W, 4) -> (..., 2) = (v_f m/s, l_f m)

A file is flax msgpack (never pickle): a header (format, agent name, scenario, observation shape,
the agent's config, the action table or bounds) and the policy params. It needs no env to load.
`policy_for` gives the act function of a planner name or a policy file, checked against an env.
"""
from __future__ import annotations

import dataclasses
import json
import pathlib
from typing import Any, Callable, Tuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from jaxocc import agents
from jaxocc.agents import planners
from jaxocc.agents.dqn import DQN
from jaxocc.files import atomic_write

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
    model: Any = None  # the agent object (DQN / SAC) built from the file: its nets, values, actions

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
    agent = agents.from_table(name, cfg, table)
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
    return atomic_write(path, serialization.msgpack_serialize(payload))


def _header(path, payload) -> dict:
    """The checked header of a decoded policy file; PolicyFileError naming what is missing."""
    if not isinstance(payload, dict):
        raise PolicyFileError(f"{path} is not a jaxocc policy: it holds a {type(payload).__name__}, not a mapping")
    missing = [k for k in ("header", "table", "params") if k not in payload]
    if missing:
        raise PolicyFileError(f"{path} is not a complete jaxocc policy: it has no {', '.join(missing)}")
    try:
        header = json.loads(payload["header"])
    except (TypeError, ValueError) as e:
        raise PolicyFileError(f"{path}: its header is not JSON ({e})") from e
    if not isinstance(header, dict):
        raise PolicyFileError(f"{path}: its header is a {type(header).__name__}, not a mapping")
    if header.get("format") != FORMAT or header.get("version") != VERSION:
        raise PolicyFileError(f"{path} is not a {FORMAT} v{VERSION} file (got {header.get('format')!r})")
    missing = [k for k in ("agent", "scenario", "obs_shape", "config", "meta") if k not in header]
    if missing:
        raise PolicyFileError(f"{path}: its header has no {', '.join(missing)}")
    if not isinstance(payload["table"], dict) or not isinstance(payload["params"], dict):
        raise PolicyFileError(f"{path}: its action table and params must be mappings")
    return header


def load(path) -> Policy:
    """The policy in file `path`; raises PolicyFileError if it is missing, corrupt or not a policy."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise PolicyFileError(f"no policy file at {path}")
    try:
        payload = serialization.msgpack_restore(path.read_bytes())
    except Exception as e:  # msgpack raises several types on truncated or foreign bytes
        raise PolicyFileError(f"{path} is not a readable jaxocc policy (truncated or corrupt?): {e}") from e
    header = _header(path, payload)
    name = header["agent"]
    try:
        agent, template = _agent_and_template(name, header["config"], header["obs_shape"], payload["table"])
        params = serialization.from_state_dict(template, payload["params"])
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise PolicyFileError(f"{path}: its config, action table or params do not fit agent {name!r} "
                              f"({type(e).__name__}: {e}); re-export the policy") from e
    for want, got in zip(jax.tree.leaves(template), jax.tree.leaves(params)):
        if tuple(want.shape) != tuple(np.shape(got)):
            raise PolicyFileError(f"{path}: params of shape {np.shape(got)} where {name!r} has {want.shape}")
    params = jax.tree.map(jnp.asarray, params)
    return Policy(agent=name, scenario=header["scenario"], obs_shape=tuple(header["obs_shape"]),
                  params=params, act_fn=jax.jit(agent.act), meta=header["meta"], config=agent.cfg, model=agent)


def policy_for(policy: str, env, env_params) -> Callable:
    """act(obs) -> action for a planner name or an exported policy file; clear errors otherwise."""
    if policy in planners.PLANNERS:
        return planners.for_env(policy, env, env_params)
    path = pathlib.Path(policy)
    if not path.suffix == ".msgpack" and not path.exists():
        raise ValueError(f"unknown planner {policy!r}; valid planners: {', '.join(planners.PLANNERS)}, "
                         "or the path of an exported policy (.msgpack)")
    loaded = load(path)
    if loaded.scenario != env.name:
        raise PolicyFileError(
            f"{path} was trained on {loaded.scenario!r}; evaluate it on that scenario, not {env.name!r}")
    loaded.check_obs_shape(env.observation_space(env_params).shape)
    return loaded.act
