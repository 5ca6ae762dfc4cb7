"""jaxocc: risk-averse motion planning under occlusion, a pure-JAX simulator and agents."""
from jaxocc.env import Env, EnvParams, EnvState, make
from jaxocc.ogm import FREE, OCCUPIED, UNKNOWN, GridParams
from jaxocc.scenes import SCENES, SceneLayout, get_layout
from jaxocc.wrappers import AutoReset

__all__ = [
    "AutoReset",
    "Env",
    "EnvParams",
    "EnvState",
    "FREE",
    "GridParams",
    "OCCUPIED",
    "SCENES",
    "SceneLayout",
    "UNKNOWN",
    "get_layout",
    "make",
]
