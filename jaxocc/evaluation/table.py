"""The paper's Table 1 for our simulator: every planner and shipped agent, both scenes, over seeds.

The shipped agents live at CHECKPOINTS/SCENE/AGENT/seedK/policy-seed0.msgpack, one folder per
training seed K (the study's `--ship` layout; policy-seed0 is the run's only vmapped seed).
`evaluate_all` runs `jaxocc.evaluate` for the three planners and each shipped seed, and
summarises each agent over its seeds: the mean and a 95% stratified-bootstrap interval over
seeds (`metrics.over_seeds`). A planner has no training seed: its interval is over episodes
(normal for r_bar, Wilson for the collision rate). `markdown` lays the results out as the
paper's table, one per scene, each cell "mean [low, high] (paper)"
(`jaxocc.evaluation.paper`), with agents that have no policy file marked missing.
"""
from __future__ import annotations

import hashlib
import json
import math
import pathlib

from jaxocc.agents import registry
from jaxocc.agents.planners import PLANNERS
from jaxocc.evaluation import evaluate, metrics
from jaxocc.evaluation.paper import PAPER
from jaxocc.files import atomic_write
from jaxocc.sim import scenes

DEFAULT_CHECKPOINTS = pathlib.Path("checkpoints")
POLICY_FILE = "policy-seed0.msgpack"
SCENES = tuple(sorted(scenes.SCENES))  # the paper's column order
AGENTS = tuple(registry.AGENTS)  # the paper's row order, then PLANNERS
METRICS = (("r_bar", "r_bar"), ("collision_pct", "coll %"), ("v_bar", "v_bar"), ("a5", "a 5th pct"))


def policy_path(checkpoints: pathlib.Path, scene: str, agent: str, seed: int = 0) -> pathlib.Path:
    """Where training seed `seed` of `agent` on `scene` is shipped."""
    return pathlib.Path(checkpoints) / scene / agent / f"seed{seed}" / POLICY_FILE


def shipped_seeds(checkpoints: pathlib.Path, scene: str, agent: str) -> list[int]:
    """The training seeds of `agent` on `scene` that have a policy file, ascending."""
    folder = pathlib.Path(checkpoints) / scene / agent
    seeds = [p.parent.name[len("seed"):] for p in folder.glob(f"seed*/{POLICY_FILE}")]
    return sorted(int(s) for s in seeds if s.isdigit() and str(int(s)) == s)


def parse_seeds(words) -> str | tuple:
    """A --seeds option: ["all"] -> "all"; ["0", "2"] -> (0, 2). Raises ValueError."""
    words = list(words)
    if words == ["all"]:
        return "all"
    try:
        seeds = tuple(int(w) for w in words)
    except ValueError:
        raise ValueError(f"--seeds takes 'all' or training seeds (integers >= 0), got {' '.join(words)!r}") from None
    if not seeds or min(seeds) < 0:
        raise ValueError(f"--seeds takes 'all' or training seeds (integers >= 0), got {' '.join(words)!r}")
    return tuple(sorted(set(seeds)))


def chosen_seeds(checkpoints, scene: str, agent: str, seeds) -> list[int]:
    """The shipped seeds of `seeds` ("all" or a tuple) for `agent` on `scene`."""
    have = shipped_seeds(checkpoints, scene, agent)
    return have if seeds == "all" else [s for s in seeds if s in have]


def file_digest(path) -> str:
    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


def code_digest() -> str:
    """SHA-256 of the jaxocc package's sources: a saved evaluation is only reused by the same code
    (a changed simulator, planner or metric measures everything again)."""
    root = pathlib.Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def interval(summary: dict, key: str):
    """(low, high) of a row's metric: over seeds for an agent, over episodes for a planner;
    None where there is none (one seed, or no episode interval for the metric)."""
    if f"{key}_seeds_ci95" in summary:
        lo, hi = summary[f"{key}_seeds_ci95"]
    elif key == "collision_pct" and "collision_pct_ci95" in summary:
        lo, hi = summary["collision_pct_ci95"]
    elif key == "r_bar" and "r_bar_ci95" in summary:
        lo, hi = summary["r_bar"] - summary["r_bar_ci95"], summary["r_bar"] + summary["r_bar_ci95"]
    else:
        return None
    return None if (math.isnan(lo) or math.isnan(hi)) else (lo, hi)


def cell(summary, key: str, paper) -> str:
    theirs = "-" if paper is None else f"{paper:g}"
    if summary is None:
        return f"missing ({theirs})"
    ours = summary[key]
    if math.isnan(ours):
        return f"- ({theirs})"
    band = interval(summary, key)
    return f"{ours:.2f}" + ("" if band is None else f" [{band[0]:.2f}, {band[1]:.2f}]") + f" ({theirs})"


def markdown(results: dict) -> str:
    """One table per scene: rows agents then planners, each with its seeds."""
    out = []
    for scene in SCENES:
        rows = results.get(scene, {})
        out.append(f"{scene}:\n")
        out.append("| agent | seeds | " + " | ".join(label for _, label in METRICS) + " |")
        out.append("|" + "---|" * (2 + len(METRICS)))
        for name in AGENTS + PLANNERS:
            row = rows.get(name)
            summary = None if row is None else row["summary"]
            seeds = "-" if row is None or name in PLANNERS else ",".join(map(str, row["seeds"]))
            cells = [cell(summary, key, PAPER[name][key][SCENES.index(scene)]) for key, _ in METRICS]
            out.append(f"| {name} | {seeds} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def evaluate_all(checkpoints=DEFAULT_CHECKPOINTS, steps: int = 10_000, seeds="all", out=None,
                 log=print) -> dict:
    """scene -> name -> {"seeds", "per_seed", "summary"} for the planners and the agents with a
    shipped seed among `seeds` ("all" or a tuple of training seeds). Each evaluation is `steps`
    env steps on evaluation seed 0 (the same scenes for every policy). `out` (JSON) is rewritten
    after every evaluation, and an evaluation already in it for the same policy file (its
    SHA-256), steps and code (`code_digest`) is reused, so a killed table resumes."""
    checkpoints = pathlib.Path(checkpoints)
    code = code_digest()
    before = _previous(out, steps, code)
    results: dict = {scene: {} for scene in SCENES}

    def run(policy: str, scene: str, digest: str) -> dict:
        old = before.get((scene, policy))
        if old is not None and old.get("sha256") == digest:
            return old
        s = evaluate.evaluate(policy, scene, steps=steps)["summary"]
        return dict(s, policy=policy, sha256=digest)

    for scene in SCENES:
        for name in AGENTS + PLANNERS:
            if name in PLANNERS:
                s = run(name, scene, "")
                results[scene][name] = {"seeds": [], "per_seed": {}, "summary": s}
            else:
                ks = chosen_seeds(checkpoints, scene, name, seeds)
                if not ks:
                    log(f"{scene:20s} {name:12s} missing (no {POLICY_FILE} under {checkpoints / scene / name}/seed*)")
                    continue
                per_seed = {}
                results[scene][name] = {"seeds": ks, "per_seed": per_seed, "summary": None}
                for k in ks:
                    path = str(policy_path(checkpoints, scene, name, k))
                    per_seed[str(k)] = run(path, scene, file_digest(path))
                    _write(out, steps, code, results)
                s = metrics.seed_summary(list(per_seed.values()))
                results[scene][name]["summary"] = s
            log(f"{scene:20s} {name:12s} r_bar {s['r_bar']:7.2f}  coll {s['collision_pct']:6.2f}%  "
                f"v_bar {s['v_bar']:5.2f}  a5 {s['a5']:6.2f}  "
                + (f"({len(results[scene][name]['seeds'])} seeds)" if name not in PLANNERS
                   else f"({s['episodes']} episodes)"))
            _write(out, steps, code, results)
    return results


def _write(out, steps: int, code: str, results: dict) -> None:
    if out is not None:
        atomic_write(out, json.dumps({"steps": steps, "code": code, "results": results, "paper": PAPER}, indent=2))


def _previous(out, steps: int, code: str) -> dict:
    """(scene, policy) -> the evaluations of an earlier table at `out` with the same steps and code."""
    if out is None or not pathlib.Path(out).exists():
        return {}
    try:
        data = json.loads(pathlib.Path(out).read_text())
    except (OSError, json.JSONDecodeError):
        return {}  # a damaged table is measured again, not trusted
    if not isinstance(data, dict) or data.get("steps") != steps or data.get("code") != code:
        return {}
    found = {}
    for scene, rows in data.get("results", {}).items():
        for row in rows.values():
            for s in list(row.get("per_seed", {}).values()) + [row.get("summary")]:
                if isinstance(s, dict) and "policy" in s:
                    found[(scene, s["policy"])] = s
    return found
