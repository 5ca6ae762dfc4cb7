"""A `gymnasium.Env` over `SumoEnv`, so that any Gymnasium agent can drive in the SUMO scenes.

    import gymnasium, sumo_bridge.gymnasium_env  # registers the ids
    env = gymnasium.make("jaxocc/SumoPedestrianCrossing-v0", difficulty=5)
    obs, info = env.reset(seed=0)

Observation: Box (size, size, 4) float32 (jaxocc's OGM, previous OGM, road raster, speed plane).
Action: Box (2,) float32, (v_f m/s, l_f m) within the JAX env's action bounds. `reset(seed=s)` gives
the scene the JAX env samples for PRNGKey(s); without a seed the next scene comes from the
env's seeded generator.
"""
from __future__ import annotations

import gymnasium
import numpy as np

from sumo_bridge.env import SumoEnv

IDS = {"jaxocc/SumoPedestrianCrossing-v0": "pedestrian_crossing", "jaxocc/SumoCurvedRoad-v0": "curved_road"}


class SumoGymEnv(gymnasium.Env):
    """Gymnasium view of SumoEnv(scene, difficulty, ...)."""

    metadata = {"render_modes": []}

    def __init__(self, scene: str = "pedestrian_crossing", difficulty: int = 5, **kwargs):
        self.sumo = SumoEnv(scene, difficulty=difficulty, **kwargs)
        self.observation_space = self.sumo.observation_space
        self.action_space = self.sumo.action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(2 ** 31 - 1))
        obs, info = self.sumo.reset(seed=int(episode_seed))
        return obs.astype(np.float32), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.sumo.step(action)
        return obs.astype(np.float32), float(reward), bool(terminated), bool(truncated), info

    def close(self):
        self.sumo.close()


for _id, _scene in IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(_id, entry_point="sumo_bridge.gymnasium_env:SumoGymEnv", kwargs={"scene": _scene})
