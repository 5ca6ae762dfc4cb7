"""The paper's eight agents by name, and how each is built for an environment.

    agent = jaxocc.agents.make("cqr-sac-pi", env, env_params, n_quantiles=16)

A name fixes the family and the fields that define the agent (target; value for the risk-neutral
agents; n_quantiles = 1 for plain DQN / SAC); other config fields may be overridden. The
conservative (cqr-*) agents value returns by q_1 by default; their `value` is the risk measure
and may be set to another one (mean, cvar:ALPHA, q:K): `make("cqr-dqn-pi", ..., value="cvar:0.25")`
is the risk-level ablation's agent, and value="mean" makes it exactly qr-dqn's config. The DQN
family acts on the discrete trajectory grid `driving_actions` (or an env's own discrete action space, like
the cliff walk).
"""
from __future__ import annotations

import numpy as np
from jaxocc.sim.gymnax_base import spaces

from jaxocc.agents.dqn import DQN, DQNConfig
from jaxocc.agents.sac import SAC, SACConfig
from jaxocc.checks import NON_NEGATIVE, NON_NEGATIVE_INT, POSITIVE, POSITIVE_INT, PROBABILITY, Range, check_fields

FAMILIES = {"dqn": DQNConfig, "sac": SACConfig}

# name: (family, the fields the name fixes, the defaults it sets that may be overridden)
AGENTS = {
    "sac": ("sac", dict(n_quantiles=1, value="mean", target="pi"), {}),
    "qr-sac": ("sac", dict(value="mean", target="pi"), {}),
    "cqr-sac-pi": ("sac", dict(target="pi"), dict(value="q1")),
    "cqr-sac-tau": ("sac", dict(target="tau"), dict(value="q1")),
    "dqn": ("dqn", dict(n_quantiles=1, value="mean", target="pi"), {}),
    "qr-dqn": ("dqn", dict(value="mean", target="pi"), {}),
    "cqr-dqn-pi": ("dqn", dict(target="pi"), dict(value="q1")),
    "cqr-dqn-tau": ("dqn", dict(target="tau"), dict(value="q1")),
}

# The range of each number of the two families' configs (their strings are checked by the
# configs' validate).
UNIT = Range(0.0, 1.0, open_low=True)  # (0, 1]
RANGES = dict(n_quantiles=POSITIVE_INT, gamma=UNIT, lr=UNIT, kappa=NON_NEGATIVE, target_period=POSITIVE_INT,
              eps_start=PROBABILITY, eps_end=PROBABILITY, eps_decay_steps=POSITIVE_INT, features=POSITIVE_INT,
              max_grad_norm=POSITIVE, polyak=UNIT, init_alpha=POSITIVE, target_entropy_per_dim=Range(-1e3, 1e3),
              warmup_steps=NON_NEGATIVE_INT)

# The DQN family's trajectory grid: final speeds as fractions of the speed limit (a negative one
# brakes at the limit), times final lateral offsets (m, left positive): 6 x 3 = 18 actions.
SPEED_FRACTIONS = (-0.4, 0.0, 0.3, 0.6, 0.8, 1.0)
LATERAL_OFFSETS = (-1.0, 0.0, 1.0)


def family(name: str) -> str:
    """"dqn" or "sac" for agent `name`; raises ValueError listing the valid names."""
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; valid agents: {', '.join(AGENTS)}")
    return AGENTS[name][0]


def fixed_fields(name: str) -> dict:
    """The config fields that agent `name` fixes (an override of one is an error)."""
    family(name)
    return AGENTS[name][1]


def config(name: str, **overrides):
    """The config (DQNConfig or SACConfig) of agent `name`, with other fields overridden.

    Raises ValueError on an unknown name, an unknown field, an override of a field that defines
    the agent, or a value out of its range (`RANGES`)."""
    fam = family(name)
    cls = FAMILIES[fam]
    fields = cls.__dataclass_fields__
    unknown = sorted(set(overrides) - set(fields))
    if unknown:
        raise ValueError(f"{', '.join(unknown)}: not {fam}-family settings; valid: {', '.join(fields)}")
    _, fixed, defaults = AGENTS[name]
    for field, value in fixed.items():
        if field in overrides and overrides[field] != value:
            raise ValueError(f"agent {name!r} has {field}={value!r}; got {overrides[field]!r}")
    cfg = check_fields(cls(**{**defaults, **overrides, **fixed}), {k: r for k, r in RANGES.items() if k in fields})
    if fam == "dqn" and cfg.eps_end > cfg.eps_start:
        raise ValueError(f"eps_end {cfg.eps_end} is above eps_start {cfg.eps_start}: epsilon is annealed from "
                         "eps_start down to eps_end")
    return cfg.validate()


def driving_actions(env_params) -> np.ndarray:
    """The discrete trajectory grid (18, 2) of (v_f m/s, l_f m) for a driving scene's params."""
    v_lim = float(env_params.layout.road.speed_limit)
    return np.array([(f * v_lim, l) for f in SPEED_FRACTIONS for l in LATERAL_OFFSETS], np.float32)


def env_table(name: str, env, env_params) -> dict:
    """The actions of agent `name` on `env`, for `from_table`: a DQN's {"n_actions": n} on a
    discrete action space, else {"actions": the driving grid (18, 2)}; a SAC's {"low", "high"}:
    the box (2,) of the continuous action space."""
    space = env.action_space(env_params)
    if family(name) == "sac":
        return {"low": space.low, "high": space.high}
    if isinstance(space, spaces.Discrete):
        return {"n_actions": space.n}
    return {"actions": driving_actions(env_params)}


def from_table(name: str, cfg, table: dict):
    """The agent `name` with config `cfg` over the actions `table` (`env_table`'s, or a policy
    file's): a DQN or a SAC, by the name's family."""
    if family(name) == "sac":
        return SAC(cfg, table["low"], table["high"])
    if "actions" in table:
        return DQN(cfg, len(table["actions"]), table["actions"])
    return DQN(cfg, int(table["n_actions"]))


def build(name: str, cfg, env, env_params):
    """The agent `name` with config `cfg` for `env`: from_table(name, cfg, env_table(...))."""
    return from_table(name, cfg, env_table(name, env, env_params))


def make(name: str, env, env_params, **overrides):
    """build(name, config(name, **overrides), env, env_params)."""
    return build(name, config(name, **overrides), env, env_params)
