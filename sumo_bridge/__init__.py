"""jaxocc's SUMO harness: the same scenes in real SUMO, run through libsumo.

    from sumo_bridge import SumoEnv
    env = SumoEnv("pedestrian_crossing", difficulty=5)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(action)   # (v_f m/s, l_f m)
"""
from sumo_bridge.binaries import SumoNotFoundError
from sumo_bridge.env import SumoEnv, SumoError
from sumo_bridge.network import Network, NetworkBuildError, build

__all__ = ["SumoEnv", "SumoError", "SumoNotFoundError", "Network", "NetworkBuildError", "build"]
