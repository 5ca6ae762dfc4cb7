"""The paper's Table 1 for our simulator: every planner and shipped agent, both scenes.

`evaluate_all` runs `jaxocc.evaluate` for the three planners and each agent with a policy file
(CHECKPOINTS/SCENE/AGENT/policy-seed0.msgpack); `markdown` lays the results out as the paper's
table, each cell "ours (paper)" (`jaxocc.evaluation.paper`), with agents that have no policy file
marked missing.
"""
from __future__ import annotations

import json
import math
import pathlib

from jaxocc.agents import registry
from jaxocc.agents.planners import PLANNERS
from jaxocc.evaluation import evaluate
from jaxocc.evaluation.paper import PAPER
from jaxocc.files import atomic_write
from jaxocc.sim import scenes

DEFAULT_CHECKPOINTS = pathlib.Path("checkpoints")
SCENES = tuple(sorted(scenes.SCENES))  # the paper's column order
AGENTS = tuple(registry.AGENTS)  # the paper's row order, then PLANNERS
METRICS = (("r_bar", "r_bar"), ("collision_pct", "coll %"), ("v_bar", "v_bar"), ("a5", "a 5th pct"))


def policy_path(checkpoints: pathlib.Path, scene: str, agent: str) -> pathlib.Path:
    return checkpoints / scene / agent / "policy-seed0.msgpack"


def cell(ours, paper) -> str:
    mine = "missing" if ours is None else ("-" if math.isnan(ours) else f"{ours:.2f}")
    theirs = "-" if paper is None else f"{paper:g}"
    return f"{mine} ({theirs})"


def markdown(results: dict) -> str:
    head = "| agent | " + " | ".join(f"{label} {scene}" for scene in SCENES for _, label in METRICS) + " |"
    lines = [head, "|" + "---|" * (1 + len(SCENES) * len(METRICS))]
    for name in AGENTS + PLANNERS:
        cells = []
        for scene in SCENES:
            summary = results.get(scene, {}).get(name)
            for key, _ in METRICS:
                ours = None if summary is None else summary[key]
                cells.append(cell(ours, PAPER[name][key][SCENES.index(scene)]))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def evaluate_all(checkpoints=DEFAULT_CHECKPOINTS, steps: int = 10_000, seeds: int = 1, out=None,
                 log=print) -> dict:
    """scene -> name -> metrics summary, for the planners and the agents that have a policy file.
    `out` (JSON) is rewritten after every evaluation."""
    checkpoints = pathlib.Path(checkpoints)
    results: dict = {scene: {} for scene in SCENES}
    for scene in SCENES:
        for name in AGENTS + PLANNERS:
            policy = name if name in PLANNERS else policy_path(checkpoints, scene, name)
            if name not in PLANNERS and not policy.exists():
                log(f"{scene:20s} {name:12s} missing ({policy})")
                continue
            s = evaluate.evaluate(str(policy), scene, steps=steps, seeds=seeds)["summary"]
            results[scene][name] = s
            log(f"{scene:20s} {name:12s} r_bar {s['r_bar']:7.2f}  coll {s['collision_pct']:6.2f}%  "
                f"v_bar {s['v_bar']:5.2f}  a5 {s['a5']:6.2f}  ({s['episodes']} episodes)")
            if out is not None:
                atomic_write(out, json.dumps(
                    {"steps": steps, "seeds": seeds, "results": results, "paper": PAPER}, indent=2))
    return results
