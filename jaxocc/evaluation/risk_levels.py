"""The risk-level ablation: CQR-DQN_pi with its value from risk-neutral to the most conservative.

The paper's CQR-DQN_pi values a return distribution by its first quantile q_1, to act and to pick
the bootstrap action. The study it implies and does not run: the same agent at the levels
`LEVELS`, from the mean (risk-neutral) through CVaR at alpha = 0.5, 0.25, 0.1 to q_1, each
trained on both scenes (one seed, 500k env steps, the curriculum, the default config), then
evaluated like Table 1 and placed on a collision rate against mean speed plot with the three
rule-based planners as reference points.

Two levels are shipped runs (their seed 0): at value=mean, cqr-dqn-pi's config is exactly
qr-dqn's (`jaxocc.agents`), and at q1 it is the shipped cqr-dqn-pi. The others live under
CHECKPOINTS/risk/SCENE/cvarALPHA and are trained (resumably) by `train_level`, i.e.

    python -m jaxocc.train --agent cqr-dqn-pi --scenario SCENE --steps 500000 \\
        --set updates_per_step=2 --set value=cvar:0.25 --out checkpoints/risk/SCENE/cvar0.25 --no-progress

(two updates per vector step, the study's budget, as the shipped runs of the two other levels).

`python -m benchmarks.ablations --parts risk` runs the study (`--train-missing` trains what is
not there first) and draws its Pareto plot.
"""
from __future__ import annotations

import json
import pathlib

from jaxocc import agents
from jaxocc.agents.planners import PLANNERS
from jaxocc.evaluation.evaluate import evaluate as evaluate_policy
from jaxocc.files import atomic_write
from jaxocc.training import RunConfig, train

LEVELS = ("mean", "cvar:0.5", "cvar:0.25", "cvar:0.1", "q1")
SHIPPED = {"mean": "qr-dqn", "q1": "cqr-dqn-pi"}  # levels whose run is a shipped agent's
TRAIN_STEPS = 500_000
STUDY_SETTINGS = (("updates_per_step", 2),)  # the study's budget, as the shipped levels' runs (docs/study.md)


def check_level(level: str) -> str:
    """`level` if it is a value spec (mean, cvar:ALPHA, q1, q:K); ValueError saying why otherwise."""
    agents.config("cqr-dqn-pi", value=level)
    return level


def run_dir(checkpoints: pathlib.Path, scene: str, level: str) -> pathlib.Path:
    """The run directory of `level` on `scene`: a shipped agent's seed 0, or CHECKPOINTS/risk/SCENE/LEVEL."""
    if level in SHIPPED:
        return pathlib.Path(checkpoints) / scene / SHIPPED[level] / "seed0"
    return pathlib.Path(checkpoints) / "risk" / scene / level.replace(":", "")


def run_config(scene: str, level: str, steps: int = TRAIN_STEPS, settings: tuple = ()):
    """The `jaxocc.training.RunConfig` of `level` (plus extra `settings` overrides)."""
    check_level(level)
    agent, value = (SHIPPED[level], {}) if level in SHIPPED else ("cqr-dqn-pi", {"value": level})
    merged = {**dict(STUDY_SETTINGS), **value, **dict(settings)}
    return RunConfig(agent=agent, scenario=scene, steps=steps, settings=tuple(sorted(merged.items()))).validate()


def train_command(checkpoints: pathlib.Path, scene: str, level: str, steps: int = TRAIN_STEPS) -> str:
    """The shell command that trains `level` on `scene` into its run directory."""
    cfg = run_config(scene, level, steps)
    sets = "".join(f" --set {k}={v}" for k, v in cfg.settings)
    return (f"python -m jaxocc.train --agent {cfg.agent} --scenario {scene} --steps {steps}{sets} "
            f"--out {run_dir(checkpoints, scene, level)} --no-progress")


def train_level(checkpoints: pathlib.Path, scene: str, level: str, steps: int = TRAIN_STEPS,
                settings: tuple = (), progress: bool = True) -> pathlib.Path:
    """Train `level` on `scene` into its run directory unless its policy exists; a run that was
    stopped resumes from its checkpoint. Returns the policy file."""
    out = run_dir(checkpoints, scene, level)
    policy = out / "policy-seed0.msgpack"
    if policy.exists():
        return policy
    cfg = run_config(scene, level, steps, settings)
    train(cfg, out, resume=(out / "checkpoint.msgpack").exists(), progress=progress,
                command=train_command(checkpoints, scene, level, steps))
    return policy


def pareto_front(points) -> list:
    """For (mean speed, collision %) points: whether each is on the Pareto front (no other point
    is at least as fast with at most as many collisions, and strictly better in one)."""
    return [not any(v2 >= v and c2 <= c and (v2 > v or c2 < c) for v2, c2 in points) for v, c in points]


def evaluate(checkpoints: pathlib.Path, scenes, levels=LEVELS, steps: int = 10_000, out=None, log=print) -> dict:
    """Table 1's evaluation (`jaxocc.evaluate`, difficulty 5, `steps` env steps) of each level and
    planner: {scene: {"levels": {level: summary | None}, "planners": {name: summary}}}. A level
    without a policy file is None, with the command that trains it logged. `out` (JSON) is
    rewritten after every evaluation."""
    for level in levels:
        check_level(level)
    results = {}

    def write():
        if out is not None:
            atomic_write(out, json.dumps({"command": "python -m benchmarks.ablations --parts risk",
                                          "steps": steps, "results": results}, indent=2))

    for scene in scenes:
        results[scene] = {"levels": {}, "planners": {}}
        for level in levels:
            path = run_dir(checkpoints, scene, level) / "policy-seed0.msgpack"
            if not path.exists():
                results[scene]["levels"][level] = None
                log(f"{scene:20s} {level:10s} missing: train it with {train_command(checkpoints, scene, level)}")
                continue
            summary = evaluate_policy(str(path), scene, steps)["summary"]
            results[scene]["levels"][level] = {**summary, "policy": str(path)}
            log(f"{scene:20s} {level:10s} collisions {summary['collision_pct']:5.1f}%, "
                f"v_bar {summary['v_bar']:.2f} m/s, r_bar {summary['r_bar']:.1f}")
            write()
        for name in PLANNERS:
            summary = evaluate_policy(name, scene, steps)["summary"]
            results[scene]["planners"][name] = summary
            log(f"{scene:20s} {name:10s} collisions {summary['collision_pct']:5.1f}%, "
                f"v_bar {summary['v_bar']:.2f} m/s, r_bar {summary['r_bar']:.1f}")
            write()
        trained = {lv: s for lv, s in results[scene]["levels"].items() if s is not None}
        front = pareto_front([(s["v_bar"], s["collision_pct"]) for s in trained.values()])
        for s, on in zip(trained.values(), front):
            s["pareto"] = on
        write()
    return results
