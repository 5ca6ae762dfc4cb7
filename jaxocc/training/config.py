"""A training run's config: agent, env (a driving scene or a gymnax task), env steps, seeds,
chunking and field overrides."""
from __future__ import annotations

import dataclasses
import math
from typing import Any

from jaxocc import agents
from jaxocc.sim import gymnax_env
from jaxocc.sim.env import make
from jaxocc.sim.scenes import N_DIFFICULTIES, SCENES
from jaxocc.training.loop import LoopConfig, split_settings

# Collection defaults for the driving scenes (docs/agents.md, "How it is built"): 4 updates
# per vector step of 16 envs, 1/4 update per env step, the ratio the scenes' learning curves show
# is enough (docs/update_budget.md); a gymnax task starts from LoopConfig's own (1 per env step).
DRIVING_LOOP = dict(num_envs=16, batch_size=64, buffer_size=50_000, learning_starts=2_000,
                    updates_per_step=4, obs_quantum=1.0 / 200.0, curriculum_period=50_000)

# The loop defaults that changed in 0.5.0 (issue 27), as they were before: a run record (run.json,
# a checkpoint) without a "loop" entry was written before then and ran with these unless its
# settings say otherwise.
LOOP_BEFORE_0_5 = dict(updates_per_step=1)


# Settings of a driving scene's training params, by name, with their defaults: `v_f_max`, the top
# of the v_f box in m/s (0: the scene's own, its speed limit + 5; docs/update_budget.md);
# `start_difficulty`, the difficulty training starts at (1..5), which the curriculum raises by one
# every `curriculum_period` env steps up to 5 (5: difficulty 5 throughout).
SCENE_SETTINGS = dict(v_f_max=0.0, start_difficulty=1)


def split_run_settings(settings: dict):
    """Split a run's flat settings into (LoopConfig fields, SCENE_SETTINGS fields, the agent's)."""
    scene = {k: v for k, v in settings.items() if k in SCENE_SETTINGS}
    loop_fields, agent_fields = split_settings({k: v for k, v in settings.items() if k not in SCENE_SETTINGS})
    return loop_fields, scene, agent_fields


def scene_params(env, params, scene_settings: dict):
    """A driving scene's training `params` with `scene_settings` (SCENE_SETTINGS fields) applied."""
    start = scene_settings.get("start_difficulty", SCENE_SETTINGS["start_difficulty"])
    params = params.replace(difficulty=int(start))
    v_f_max = scene_settings.get("v_f_max", SCENE_SETTINGS["v_f_max"])
    if v_f_max:
        low = params.dynamics.v_f_range[0]
        params = params.replace(dynamics=params.dynamics.replace(v_f_range=(low, float(v_f_max))))
    return env.check_params(params)


def check_scene_settings(scene_settings: dict, scenario: str, agent: str) -> None:
    """Raise ValueError, naming the setting, its range and what to do, unless `scene_settings`
    fit a run of `agent` on `scenario`: both are a driving scene's; `v_f_max` for the SAC family
    (the DQN family acts on its own grid, `agents.driving_actions`), 0 or in (0, the scene's own
    top]; `start_difficulty` an int in 1..N_DIFFICULTIES."""
    if not scene_settings:
        return
    if gymnax_env.is_gymnax(scenario):
        raise ValueError(f"{', '.join(sorted(scene_settings))} set a driving scene's params; {scenario} is a "
                         f"gymnax task: leave {'them' if len(scene_settings) > 1 else 'it'} out")
    start = scene_settings.get("start_difficulty", SCENE_SETTINGS["start_difficulty"])
    if isinstance(start, bool) or not isinstance(start, int) or not 1 <= start <= N_DIFFICULTIES:
        raise ValueError(f"start_difficulty must be an int in 1..{N_DIFFICULTIES} (the difficulty training "
                         f"starts at; the curriculum raises it from there), got {start!r}")
    v_f_max = scene_settings.get("v_f_max", 0.0)
    if isinstance(v_f_max, bool) or not isinstance(v_f_max, (int, float)):
        raise ValueError(f"v_f_max must be a number (m/s), got {v_f_max!r}")
    if v_f_max == 0.0:
        return
    if agents.family(agent) != "sac":
        raise ValueError(f"v_f_max sets the top of the SAC family's v_f box; {agent} acts on the DQN family's "
                         "grid of v_f (agents.driving_actions), which it does not change: leave it out")
    top = float(make(scenario).make_params().dynamics.v_f_range[1])
    if not 0.0 < v_f_max <= top:
        raise ValueError(f"v_f_max must be 0 (the scene's own v_f box) or a speed in (0, {top:g}] m/s, the "
                         f"{scenario} box's own top (its speed limit + 5), got {v_f_max}")


def loop_defaults(scenario: str) -> dict:
    """The loop settings a run on `scenario` starts from: DRIVING_LOOP for a driving scene (its
    curriculum, uint8 observations), LoopConfig's own defaults for a gymnax task."""
    return {} if gymnax_env.is_gymnax(scenario) else DRIVING_LOOP


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """One training run: `steps` env steps per seed for `seeds` seeds of agent `agent`."""

    agent: str
    scenario: str = "pedestrian_crossing"  # a driving scene, or "gymnax:ENV-ID" (e.g. gymnax:CartPole-v1)
    steps: int = 500_000
    seeds: int = 1
    seed: int = 0
    chunk: int = 250  # vector steps per compiled chunk
    checkpoint_every: int = 50_000  # env steps per seed
    settings: tuple = ()  # (name, value) overrides of LoopConfig and agent config fields

    def validate(self) -> "RunConfig":
        agents.family(self.agent)
        if gymnax_env.is_gymnax(self.scenario):
            gymnax_env.make(self.scenario)  # an unknown id: ValueError with the valid ones
        elif self.scenario not in SCENES:
            raise ValueError(f"unknown scenario {self.scenario!r}; valid scenarios: {', '.join(SCENES)}, "
                             f"or {gymnax_env.PREFIX}ENV-ID for a gymnax task")
        for name in ("steps", "seeds", "chunk", "checkpoint_every"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        check_settings(self.agent, dict(self.settings), self.scenario)
        return self

    @property
    def steps_per_chunk(self) -> int:
        """Env steps per seed in one compiled chunk: `chunk` vector steps of num_envs envs."""
        return self.chunk * dict(self.settings).get("num_envs", self.loop_config().num_envs)

    def loop_config(self) -> LoopConfig:
        """The run's LoopConfig: `loop_defaults` of its scenario with its loop overrides."""
        return LoopConfig(**{**loop_defaults(self.scenario), **split_run_settings(dict(self.settings))[0]})

    @property
    def steps_trained(self) -> int:
        """Env steps per seed the run trains: whole chunks, at least `steps`."""
        return math.ceil(self.steps / self.steps_per_chunk) * self.steps_per_chunk

    def to_json(self) -> dict:
        return dict(dataclasses.asdict(self), settings=dict(self.settings))

    def record(self) -> dict:
        """The run as `resolved` compares it: its config with the LoopConfig it runs with."""
        return resolved(self.to_json(), loop_dict(self.loop_config()))

    @classmethod
    def from_json(cls, saved: dict) -> "RunConfig":
        """The validated config of `to_json`'s dict (a run.json's "config"); ValueError where it is not one."""
        if not isinstance(saved, dict):
            raise ValueError(f"a run config is a dict, got {type(saved).__name__}")
        unknown = set(saved) - {f.name for f in dataclasses.fields(cls)}
        if unknown or "agent" not in saved:
            raise ValueError(f"not a run config: unknown fields {sorted(unknown)}" if unknown else "not a run config: no agent")
        return cls(**dict(saved, settings=tuple(sorted(dict(saved.get("settings", {})).items())))).validate()


def loop_dict(loop: LoopConfig) -> dict:
    """Every field of `loop`, by name (the "loop" entry of a run.json and a checkpoint)."""
    return {name: getattr(loop, name) for name in LoopConfig.__dataclass_fields__}


def recorded_loop(config: dict, loop: dict | None) -> dict:
    """The LoopConfig fields a recorded run (`config`: a run.json's "config") trained with: its
    `loop` entry, or for a record without one (before 0.5.0) the defaults then
    (`LOOP_BEFORE_0_5`) with its settings."""
    if loop is not None:
        if not isinstance(loop, dict) or set(loop) != set(LoopConfig.__dataclass_fields__):
            raise ValueError(f"a run record's loop must name every LoopConfig field, got {loop!r}")
        return dict(loop)
    scenario = config.get("scenario", RunConfig.scenario)
    loop_fields = split_run_settings(dict(config.get("settings", {})))[0]
    return loop_dict(LoopConfig(**{**loop_defaults(scenario), **LOOP_BEFORE_0_5, **loop_fields}))


def resolved(config: dict, loop: dict | None = None) -> dict:
    """A recorded run's config with its loop settings replaced by the whole LoopConfig it ran with
    (`recorded_loop`) under "loop": two records train alike where these agree (steps aside),
    whichever defaults were in force when each was written."""
    return dict(config, settings=apart_from_loop(config.get("settings", {})), loop=recorded_loop(config, loop))


def apart_from_loop(settings: dict) -> dict:
    """`settings` without the LoopConfig fields (which a record's "loop" holds whole)."""
    return {k: v for k, v in dict(settings).items() if k not in LoopConfig.__dataclass_fields__}


def config_of_record(config: dict, loop: dict | None = None) -> RunConfig:
    """The RunConfig that trains as the recorded run did under today's defaults: its settings with
    every loop field that differs from today's default pinned (a run of 0.4.0 at its default
    1 update per vector step gets updates_per_step=1)."""
    cfg = RunConfig.from_json(config)
    defaults = loop_dict(LoopConfig(**loop_defaults(cfg.scenario)))
    pinned = {k: v for k, v in recorded_loop(config, loop).items() if v != defaults[k]}
    return dataclasses.replace(cfg, settings=tuple(sorted({**dict(cfg.settings), **pinned}.items()))).validate()


def difference(saved: dict, current: dict, label: str) -> str:
    """The fields of two `resolved` records that differ, '; '-joined, each as 'name: LABEL A, now
    B' (settings and loop fields by their own names)."""
    def flat(r):
        return {**{k: v for k, v in r.items() if k not in ("settings", "loop")}, **r["settings"], **r["loop"]}

    a, b = flat(saved), flat(current)
    agent, scenario = current.get("agent"), current.get("scenario", RunConfig.scenario)

    def value(r, k):  # a setting a side leaves out: the default in force
        return r[k] if k in r else default_setting(agent, k, scenario)

    return "; ".join(f"{k}: {label} {value(a, k)!r}, now {value(b, k)!r}"
                     for k in sorted(set(a) | set(b)) if value(a, k) != value(b, k))


def check_settings(agent: str, settings: dict, scenario: str = "pedestrian_crossing") -> None:
    """Raise ValueError, naming the setting, its value and its range, unless `settings` (overrides
    of LoopConfig and agent config fields, over `loop_defaults(scenario)`) are valid for a run of
    `agent`: the one check of every --set, made before any work (`LoopConfig.validate`,
    `agents.config`)."""
    loop_fields, scene_fields, agent_fields = split_run_settings(settings)
    check_scene_settings(scene_fields, scenario, agent)
    LoopConfig(**{**loop_defaults(scenario), **loop_fields}).validate()
    agents.config(agent, **agent_fields)


def default_setting(agent: str, key: str, scenario: str = "pedestrian_crossing"):
    """The value in force for setting `key` when a run of `agent` on `scenario` does not override
    it (None for a name that is no setting)."""
    if key in SCENE_SETTINGS:
        return SCENE_SETTINGS[key]
    if key in loop_defaults(scenario):
        return loop_defaults(scenario)[key]
    if key in LoopConfig.__dataclass_fields__:
        return LoopConfig.__dataclass_fields__[key].default
    try:
        return getattr(agents.config(agent), key, None)
    except ValueError:
        return None


def parse_settings(items) -> tuple:
    """KEY=VALUE strings -> ((key, typed value), ...), typed by the field's default."""
    fields = {**LoopConfig.__dataclass_fields__,
              **{k: dataclasses.field(default=v) for k, v in SCENE_SETTINGS.items()}}
    for cls in agents.FAMILIES.values():
        fields.update(cls.__dataclass_fields__)
    out = []
    for item in items or []:
        key, sep, raw = item.partition("=")
        if not sep or key not in fields:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE with KEY one of {', '.join(sorted(fields))}")
        default: Any = fields[key].default
        try:
            value = type(default)(raw)
        except ValueError:
            kind = type(default).__name__
            raise ValueError(f"--set {item!r}: {key} takes {'an' if kind[0] in 'aeiou' else 'a'} {kind}") from None
        out.append((key, value))
    return tuple(sorted(out))
