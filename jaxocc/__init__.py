"""jaxocc: risk-averse motion planning under occlusion, a pure-JAX simulator and agents.

Layers, each importing only from those above it in this list: `jaxocc.sim` (the simulator),
`jaxocc.agents` (losses, networks, the two families, the registry, policy files, planners),
`jaxocc.training` (replay, the compiled loop, runs and checkpoints) and `jaxocc.evaluation`
(metrics, evaluation, Table 1, ablations, the demo).
"""
from jaxocc.sim.env import Env, InvalidActionError, clear_errors, make
from jaxocc.sim.ogm import FREE, OCCUPIED, UNKNOWN, GridParams
from jaxocc.sim.scenes import SCENES, SceneLayout, get_layout
from jaxocc.sim.state import EnvParams, EnvState

__all__ = [
    "Env",
    "EnvParams",
    "EnvState",
    "FREE",
    "InvalidActionError",
    "GridParams",
    "OCCUPIED",
    "SCENES",
    "SceneLayout",
    "UNKNOWN",
    "clear_errors",
    "get_layout",
    "make",
]
