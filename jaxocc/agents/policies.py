"""Exported policies: small standalone files with the params and the config needed to act.

    policy = jaxocc.agents.policies.load("checkpoints/pedestrian_crossing/cqr-dqn-pi/seed0/policy-seed0.msgpack")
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
        """The env action (..., 2) for observations (..., *obs_shape); ValueError on another shape.

        An observation holding NaN or inf gets a NaN action (an index action, a discrete env's,
        cannot be NaN and is left as it is): the env replaces it by "hold speed and offset" and
        sets info["invalid_action"] (checked mode raises), so a broken observation is flagged,
        never driven on confidently."""
        shape = tuple(jnp.shape(obs))
        if shape[len(shape) - len(self.obs_shape):] != tuple(self.obs_shape):
            raise ValueError(f"policy {self.agent!r} reads observations (..., {', '.join(map(str, self.obs_shape))}), "
                             f"got shape {shape}")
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


def _flag_non_finite(act: Callable, obs_dims: int) -> Callable:
    """act(params, obs), with a NaN action where the observation holds NaN or inf (`Policy.act`)."""
    def guarded(params, obs):
        action = act(params, obs)
        if not jnp.issubdtype(action.dtype, jnp.floating):
            return action
        finite = jnp.all(jnp.isfinite(obs), axis=tuple(range(-obs_dims, 0)))
        return jnp.where(finite[..., None], action, jnp.nan)
    return guarded


def _non_finite(tree) -> list[str]:
    """The paths of the float arrays in `tree` that hold NaN or inf."""
    return ["/".join(str(getattr(k, "key", k)) for k in keys)
            for keys, x in jax.tree_util.tree_flatten_with_path(tree)[0]
            if np.issubdtype(np.asarray(x).dtype, np.floating) and not np.all(np.isfinite(x))]


def action_table(agent) -> dict:
    """What maps the agent's outputs to env actions, for the file."""
    if isinstance(agent, DQN):  # a trajectory grid, or an env's own discrete actions (indices)
        if agent.action_table is None:
            return {"n_actions": np.int64(agent.n_actions)}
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
    """The policy in file `path`; raises PolicyFileError if it is missing, corrupt, not a policy,
    or holds NaN or inf."""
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
    bad = _non_finite({"table": payload["table"], "params": params})
    if bad:
        raise PolicyFileError(f"{path} holds NaN or inf in {', '.join(bad[:3])}{' ...' if len(bad) > 3 else ''}: "
                              "the policy is broken (a training that diverged?); retrain it or restore a good copy")
    params = jax.tree.map(jnp.asarray, params)
    obs_shape = tuple(header["obs_shape"])
    return Policy(agent=name, scenario=header["scenario"], obs_shape=obs_shape, params=params,
                  act_fn=jax.jit(_flag_non_finite(agent.act, len(obs_shape))), meta=header["meta"], config=agent.cfg,
                  model=agent)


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
