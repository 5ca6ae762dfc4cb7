"""A training run's config: agent, scene, env steps, seeds, chunking and field overrides."""
from __future__ import annotations

import dataclasses
import math
from typing import Any

from jaxocc import agents
from jaxocc.sim.scenes import SCENES
from jaxocc.training.loop import LoopConfig

# Collection defaults for the driving scenes (see the README's training section for why).
DRIVING_LOOP = dict(num_envs=16, batch_size=64, buffer_size=50_000, learning_starts=2_000,
                    updates_per_step=1, obs_quantum=1.0 / 200.0, curriculum_period=50_000)


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """One training run: `steps` env steps per seed for `seeds` seeds of agent `agent`."""

    agent: str
    scenario: str = "pedestrian_crossing"
    steps: int = 500_000
    seeds: int = 1
    seed: int = 0
    chunk: int = 250  # vector steps per compiled chunk
    checkpoint_every: int = 50_000  # env steps per seed
    settings: tuple = ()  # (name, value) overrides of LoopConfig and agent config fields

    def validate(self) -> "RunConfig":
        agents.family(self.agent)
        if self.scenario not in SCENES:
            raise ValueError(f"unknown scenario {self.scenario!r}; valid scenarios: {', '.join(SCENES)}")
        for name in ("steps", "seeds", "chunk", "checkpoint_every"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        return self

    @property
    def steps_per_chunk(self) -> int:
        """Env steps per seed in one compiled chunk: `chunk` vector steps of num_envs envs."""
        return self.chunk * dict(self.settings).get("num_envs", DRIVING_LOOP["num_envs"])

    @property
    def steps_trained(self) -> int:
        """Env steps per seed the run trains: whole chunks, at least `steps`."""
        return math.ceil(self.steps / self.steps_per_chunk) * self.steps_per_chunk

    def to_json(self) -> dict:
        return dict(dataclasses.asdict(self), settings=dict(self.settings))


def default_setting(agent: str, key: str):
    """The value in force for setting `key` when a run of `agent` does not override it (None for
    a name that is no setting)."""
    if key in DRIVING_LOOP:
        return DRIVING_LOOP[key]
    if key in LoopConfig.__dataclass_fields__:
        return LoopConfig.__dataclass_fields__[key].default
    try:
        return getattr(agents.config(agent), key, None)
    except ValueError:
        return None


def parse_settings(items) -> tuple:
    """KEY=VALUE strings -> ((key, typed value), ...), typed by the field's default."""
    fields = {**LoopConfig.__dataclass_fields__}
    for cls in agents.FAMILIES.values():
        fields.update(cls.__dataclass_fields__)
    out = []
    for item in items or []:
        key, sep, raw = item.partition("=")
        if not sep or key not in fields:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE with KEY one of {', '.join(sorted(fields))}")
        default: Any = fields[key].default
        try:
            value = type(default)(raw) if not isinstance(default, bool) else raw.lower() in ("1", "true", "yes")
        except ValueError:
            raise ValueError(f"--set {item!r}: {key} takes a {type(default).__name__}") from None
        out.append((key, value))
    return tuple(sorted(out))
