"""The agents: losses, networks, the DQN and SAC families, the registry of the paper's eight names,
exported policy files and the rule-based planners.

`jaxocc.agents.make(name, env, params)` and the other registry functions are re-exported here.
"""
from jaxocc.agents.registry import (AGENTS, FAMILIES, build, config, driving_actions, env_table, family,
                                    fixed_fields, from_table, make)

__all__ = ["AGENTS", "FAMILIES", "build", "config", "driving_actions", "env_table", "family", "fixed_fields",
           "from_table", "make"]
