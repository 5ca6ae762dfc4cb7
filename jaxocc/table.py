"""The paper's Table 1 for our simulator: every planner and shipped agent, both scenes.

`evaluate_all` runs `jaxocc.evaluate` for the three planners and each agent with a policy file
(CHECKPOINTS/SCENE/AGENT/policy-seed0.msgpack); `markdown` lays the results out as the paper's
table, each cell "ours (paper)", with agents that have no policy file marked missing.
"""
from __future__ import annotations

import json
import math
import pathlib

DEFAULT_CHECKPOINTS = pathlib.Path("checkpoints")
SCENES = ("curved_road", "pedestrian_crossing")  # the paper's column order
AGENTS = ("sac", "qr-sac", "cqr-sac-pi", "cqr-sac-tau", "dqn", "qr-dqn", "cqr-dqn-pi", "cqr-dqn-tau")
PLANNERS = ("fixed", "naive", "aware")
METRICS = (("r_bar", "r_bar"), ("collision_pct", "coll %"), ("v_bar", "v_bar"), ("a5", "a 5th pct"))

# The paper's Table 1: (curved road, pedestrian crossing) per metric; None where it gives none.
PAPER = {
    "sac": {"r_bar": (133.12, 75.86), "collision_pct": (37.56, 17.19), "v_bar": (9.90, 9.25), "a5": (-2.47, -3.08)},
    "qr-sac": {"r_bar": (110.73, 83.43), "collision_pct": (26.05, 17.81), "v_bar": (8.36, 9.11), "a5": (-3.50, -2.87)},
    "cqr-sac-pi": {"r_bar": (121.6, 103.01), "collision_pct": (3.71, 6.38), "v_bar": (4.15, 7.03), "a5": (-2.21, -1.83)},
    "cqr-sac-tau": {"r_bar": (164.88, 109.93), "collision_pct": (49.23, 41.96), "v_bar": (11.01, 9.81), "a5": (-1.19, 0.0)},
    "dqn": {"r_bar": (141.91, 102.50), "collision_pct": (38.66, 24.29), "v_bar": (10.52, 8.13), "a5": (-4.0, -2.0)},
    "qr-dqn": {"r_bar": (128.53, 105.24), "collision_pct": (20.26, 16.7), "v_bar": (8.04, 7.46), "a5": (-4.0, -2.0)},
    "cqr-dqn-pi": {"r_bar": (35.75, 104.97), "collision_pct": (14.47, 10.1), "v_bar": (2.26, 5.68), "a5": (-2.0, -2.0)},
    "cqr-dqn-tau": {"r_bar": (23.81, 21.01), "collision_pct": (38.23, None), "v_bar": (0.94, 0.0), "a5": (0.0, 0.0)},
    "fixed": {"r_bar": (147.59, 114.18), "collision_pct": (50.47, 45.31), "v_bar": (14.54, 9.51), "a5": (0.64, 0.17)},
    "naive": {"r_bar": (140.84, 116.95), "collision_pct": (26.92, 27.25), "v_bar": (8.81, 8.28), "a5": (-2.66, -1.96)},
    "aware": {"r_bar": (134.79, 100.51), "collision_pct": (0.0, 4.03), "v_bar": (7.26, 6.04), "a5": (-3.07, -3.43)},
}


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
    from jaxocc import evaluate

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
                pathlib.Path(out).write_text(json.dumps(
                    {"steps": steps, "seeds": seeds, "results": results, "paper": PAPER}, indent=2))
    return results
