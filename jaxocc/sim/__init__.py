"""The simulator: scenes, the ego's motion, actors, the OGM observation, collisions, the reward and the env."""
