"""Training: the replay buffer, the compiled collection-and-update loop, run configs, checkpoints,
runs and the CLI (`python -m jaxocc.train`)."""
from jaxocc.training.checkpoints import CheckpointError
from jaxocc.training.config import RunConfig, parse_settings
from jaxocc.training.run import TrainingError, read_metrics, train

__all__ = ["CheckpointError", "RunConfig", "TrainingError", "parse_settings", "read_metrics", "train"]
