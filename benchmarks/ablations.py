"""How does the return depend on the scene, and which scene is worst? Gradients through the simulator.

    python -m benchmarks.ablations [--parts sensitivity worst-case risk] [--scenes ...]
        [--policies fixed naive aware ...] [--keys 8] [--temperature 0.1] [--grid 11]
        [--search-iters 30] [--no-sumo] [--risk-levels mean cvar:0.5 ...] [--risk-steps 10000]
        [--train-missing] [--out benchmarks/results]

- Sensitivity. For each policy (the planners and every shipped agent by default) and scene, the
  mean smooth return and survival over `--keys` episodes, and their gradients with respect to
  every scene parameter (`jaxocc.evaluation.ablation`) at the default scene, from one backward pass. Beside
  them, a grid sweep of the hard simulator over each parameter's valid range (`--grid` values
  each, the same episodes), whose slope at the default is read off by central differences of the
  neighbouring grid points. Both are timed (after compiling), and the rollout counts are given.
- Worst-case search. For each planner and scene, from an episode it survives at the default
  scene, projected Adam steps on the scene parameters minimise its smooth survival. The found
  scene is replayed in the hard simulator and, unless --no-sumo, in SUMO; `--keys` random scenes
  of the same ranges (the same episode draws) give the random baseline.
- Risk levels (`jaxocc.evaluation.risk_levels`). CQR-DQN_pi with its value at mean, cvar:0.5,
  cvar:0.25, cvar:0.1 and q1, evaluated like Table 1 (`--risk-steps` env steps, difficulty 5),
  on a collision rate against mean speed (Pareto) plot with the three planners. The mean and q1
  levels are the shipped qr-dqn and cqr-dqn-pi seed 0; `--train-missing` trains (or resumes) any
  level that is not there, at the study's budget, under an hour each here (the curve's two runs:
  43 and 55 min of training chunks by their metrics.jsonl).

Writes OUT/ablations.json, OUT/ablation_sensitivity.png and OUT/worst_case_SCENE_POLICY.png (the
first two parts), OUT/risk_levels.json and OUT/risk_pareto.png (the last), each JSON rewritten
as its results come in.

The module is about 370 lines because it is the one CLI of the study's three parts (sensitivity,
worst case, risk levels), each a short function over `jaxocc.evaluation.ablation`, with their
resume-by-arguments bookkeeping and plots; the risk-level study itself is `jaxocc.evaluation.risk_levels`.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from jaxocc.agents import planners, policies  # noqa: E402
from jaxocc.evaluation import ablation, risk_levels  # noqa: E402
from jaxocc.evaluation.table import AGENTS, PLANNERS, policy_path  # noqa: E402
from jaxocc.files import atomic_write  # noqa: E402
from jaxocc.sim import render  # noqa: E402
from jaxocc.sim.env import make  # noqa: E402
from jaxocc.sim.scenes import SCENES  # noqa: E402
from sumo_bridge.env import SumoEnv  # noqa: E402
from sumo_bridge.evaluation import load_policy  # noqa: E402

DEFAULT_OUT = pathlib.Path("benchmarks/results")
PARTS = ("sensitivity", "worst-case", "risk")


def policy_act(name: str, env, params, checkpoints: pathlib.Path):
    """act(obs) for a planner name or a shipped agent's name. Planners read the hard observation
    (`smooth_return(..., hard_obs=True)`), networks the smooth one."""
    if name in PLANNERS:
        return planners.for_env(name, env, params)
    policy = policies.load(policy_path(checkpoints, env.name, name))
    return lambda obs: policy.act(obs[None])[0]


def sensitivity(env, params, hard, act, keys, steps, grid_n, hard_obs):
    """Gradients from one backward pass and slopes from a hard grid sweep, both timed."""
    values = ablation.default_values(params)
    grad_fn = ablation.sensitivity_fn(env, params, keys, act, steps, hard_obs=hard_obs)
    start = time.perf_counter()
    jax.block_until_ready(grad_fn(values))
    compile_and_run = time.perf_counter() - start
    start = time.perf_counter()
    (ret, surv), (d_ret, d_surv) = jax.block_until_ready(grad_fn(values))
    grad_seconds = time.perf_counter() - start

    hard_fn = jax.jit(lambda v: ablation.mean_return(env, hard, keys, act, steps, v, hard_obs=hard_obs))
    jax.block_until_ready(hard_fn(values))
    sweep, start = {}, time.perf_counter()
    for name, v0 in values.items():
        lo, hi = ablation.PARAMETERS[name][1]
        xs = np.linspace(lo, hi, grid_n)
        rs = [hard_fn({**values, name: jnp.float32(x)}) for x in xs]
        r = np.array([float(a) for a, _ in rs])
        s = np.array([float(b) for _, b in rs])
        i = int(np.clip(np.searchsorted(xs, float(v0)), 1, grid_n - 2))
        slope = lambda y: float((y[i + 1] - y[i - 1]) / (xs[i + 1] - xs[i - 1]))  # noqa: E731
        sweep[name] = {"values": xs.tolist(), "return": r.tolist(), "survival": s.tolist(),
                       "d_return": slope(r), "d_survival": slope(s)}
    grid_seconds = time.perf_counter() - start
    k = int(keys.shape[0])
    return {
        "default_values": {n: float(v) for n, v in values.items()},
        "smooth_return": float(ret), "smooth_survival": float(surv),
        "d_return": {n: float(v) for n, v in d_ret.items()}, "d_survival": {n: float(v) for n, v in d_surv.items()},
        "grid": sweep,
        "seconds": {"gradient_pass": grad_seconds, "gradient_compile_and_first_pass": compile_and_run,
                    "grid_sweep": grid_seconds},
        "rollouts": {"gradient": k, "grid_sweep": k * grid_n * len(values)},
    }


def worst_case(env, params, hard, act, steps, n_random, iters, seed=0, hard_obs=True):
    """Search from an episode the policy survives; verify in the hard simulator; random baseline."""
    values = ablation.default_values(params)
    names = tuple(values)
    surv_hard = jax.jit(lambda v, k: ablation.smooth_return(env, ablation.with_values(hard, v), k, act, steps)[1])
    for i in range(64):
        key = jax.random.PRNGKey(seed + i)
        if float(surv_hard(values, key)) > 0.5:
            break
    else:
        return None
    rng = np.random.default_rng(seed)
    randoms = [{n: jnp.float32(rng.uniform(*ablation.PARAMETERS[n][1])) for n in names} for _ in range(n_random)]
    random_survival = [float(surv_hard(v, key)) for v in randoms]
    start = time.perf_counter()
    found, smooth_surv, trace = ablation.worst_case(env, params, key, act, steps, iters=iters, starts=[values],
                                                    hard_obs=hard_obs)
    seconds = time.perf_counter() - start
    return {
        "episode_key": seed + i, "start": {n: float(v) for n, v in values.items()},
        "found": {n: float(v) for n, v in found.items()}, "smooth_survival_trace": trace,
        "hard_survival_at_start": float(surv_hard(values, key)),
        "hard_survival_found": float(surv_hard(found, key)),
        "random_scenes": n_random, "random_hard_collision_pct": 100.0 * (1.0 - float(np.mean(random_survival))),
        "search_seconds": seconds, "key": key, "values": found,
    }


def verify_in_sumo(scene, hard, values, key, policy_name, steps):
    """Replay the found scene in SUMO with the same planner: whether it collides."""
    layout = ablation.with_values(hard, {n: float(v) for n, v in values.items()}).layout  # plain floats for SUMO
    env = make(scene)
    act = load_policy(policy_name, env, hard)
    with SumoEnv(scene, difficulty=int(hard.difficulty), layout=layout) as sumo:
        obs, _ = sumo.reset(seed=0, key=key)
        for _ in range(steps):
            obs, _, term, trunc, info = sumo.step(jax.device_get(act(obs)))
            if term or trunc:
                break
    return {"collision": bool(info["collision"]), "sumo_collision_report": bool(info["sumo_collision"])}


def render_collision(path, env, hard, values, key, act, steps):
    """PNG of the found scene in the hard simulator at the step it collides (or its last)."""
    p = ablation.with_values(hard, values)
    obs, state = env.reset(key, p)
    step = jax.jit(lambda s, o: env.step_env(None, s, act(o), p))
    for _ in range(steps):
        new_obs, new_state, _, terminated, info = step(state, obs)
        if bool(terminated | info["truncated"]):
            return render.render(path, env, new_state, new_obs, p)
        obs, state = new_obs, new_state
    return render.render(path, env, state, obs, p)


def plot_sensitivity(path, results):
    scenes = list(results)
    fig, axes = plt.subplots(1, len(scenes), figsize=(7 * len(scenes), 4.5), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        rows = results[scene]
        policies = list(rows)
        names = list(next(iter(rows.values()))["d_return"])
        width = 0.8 / max(1, len(policies))
        for j, pol in enumerate(policies):
            x = np.arange(len(names)) + j * width
            ax.bar(x, [rows[pol]["d_return"][n] for n in names], width, label=f"{pol} (gradient)",
                   color=plt.cm.tab20(j % 20))
            ax.scatter(x, [rows[pol]["grid"][n]["d_return"] for n in names], color="k", s=10, zorder=3)
        ax.set_xticks(np.arange(len(names)) + 0.4 - width / 2)
        ax.set_xticklabels(names, rotation=20)
        ax.axhline(0, color="grey", lw=0.5)
        ax.set_title(f"{scene}: d(mean smooth return)/d(parameter); dots: hard grid slope")
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


PLANNER_MARKERS = {"fixed": "x", "naive": "+", "aware": "*"}  # the risk plot's reference marks


def plot_pareto(path, results: dict) -> pathlib.Path:
    """The Pareto plot: collision % against mean speed per level (95% Wilson bars), the levels
    joined from mean to q1, the front's points filled; the planners as black reference marks."""
    scenes = list(results)
    fig, axes = plt.subplots(1, len(scenes), figsize=(max(8.0, 6.5 * len(scenes)), 4.8), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        levels = {lv: s for lv, s in results[scene]["levels"].items() if s is not None}
        v = [s["v_bar"] for s in levels.values()]
        c = [s["collision_pct"] for s in levels.values()]
        bounds = [s["collision_pct_ci95"] for s in levels.values()]
        err = [[y - lo for y, (lo, _) in zip(c, bounds)], [hi - y for y, (_, hi) in zip(c, bounds)]]
        ax.errorbar(v, c, yerr=err, color="tab:blue", lw=1, capsize=3, zorder=2, label="CQR-DQN$_\\pi$ by value")
        for (lv, s), x, y in zip(levels.items(), v, c):
            ax.scatter([x], [y], s=55, zorder=3, edgecolor="tab:blue",
                       facecolor="tab:blue" if s.get("pareto") else "white")
            ax.annotate(lv, (x, y), textcoords="offset points", xytext=(6, 4), fontsize=8)
        for name, s in results[scene]["planners"].items():
            ax.scatter([s["v_bar"]], [s["collision_pct"]], marker=PLANNER_MARKERS.get(name, "o"), s=80,
                       color="k", zorder=3)
            ax.annotate(name, (s["v_bar"], s["collision_pct"]), textcoords="offset points", xytext=(6, -10),
                        fontsize=8)
        missing = [lv for lv, s in results[scene]["levels"].items() if s is None]
        ax.set_title(f"{scene}" + (f" (missing: {', '.join(missing)})" if missing else ""))
        ax.set_xlabel("mean speed v_bar (m/s)")
        ax.set_ylabel("collision rate (% of episodes)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle("Risk-level ablation. Filled: the levels' Pareto front (better is lower right)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return pathlib.Path(path)


def run_risk(checkpoints, scenes, out_dir, levels=risk_levels.LEVELS, steps: int = 10_000,
             train_missing: bool = False, log=print) -> dict:
    """The study: train the missing levels if asked, evaluate, write OUT/risk_levels.json and
    OUT/risk_pareto.png."""
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if train_missing:
        for scene in scenes:
            for level in levels:
                log(f"training {level} on {scene} (resumable): {risk_levels.train_command(checkpoints, scene, level)}")
                risk_levels.train_level(checkpoints, scene, level, progress=sys.stderr.isatty())
    results = risk_levels.evaluate(checkpoints, scenes, levels, steps, out=out_dir / "risk_levels.json", log=log)
    png = plot_pareto(out_dir / "risk_pareto.png", results)
    log(f"wrote {out_dir / 'risk_levels.json'} and {png}")
    return results


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--parts", nargs="+", default=list(PARTS), help=f"any of: {', '.join(PARTS)}")
    parser.add_argument("--scenes", nargs="+", default=list(SCENES))
    parser.add_argument("--policies", nargs="+", default=None, help="planners and shipped agents (default: all)")
    parser.add_argument("--keys", type=int, default=8, help="episodes per mean, and random scenes")
    parser.add_argument("--steps", type=int, default=14, help="rollout length (steps of 1 s)")
    parser.add_argument("--temperature", type=float, default=0.1, help="smooth mode temperature (m)")
    parser.add_argument("--search-temperature", type=float, default=0.3, help="temperature of the search (m)")
    parser.add_argument("--grid", type=int, default=11, help="hard grid values per parameter")
    parser.add_argument("--search-iters", type=int, default=30)
    parser.add_argument("--checkpoints", type=pathlib.Path, default=pathlib.Path("checkpoints"))
    parser.add_argument("--no-sumo", action="store_true", help="do not verify the worst cases in SUMO")
    parser.add_argument("--risk-levels", nargs="+", default=None, help="values of CQR-DQN_pi (default: all five)")
    parser.add_argument("--risk-steps", type=int, default=10_000, help="env steps per risk-level evaluation")
    parser.add_argument("--train-missing", action="store_true", help="train the risk levels' missing runs first")
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    bad = [p for p in args.parts if p not in PARTS]
    if bad:
        parser.error(f"unknown part(s) {', '.join(bad)}; valid parts: {', '.join(PARTS)}")
    if args.risk_steps <= 0:
        parser.error("--risk-steps must be > 0")
    if args.keys <= 0 or args.steps <= 0 or args.grid < 3 or args.search_iters <= 0:
        parser.error("--keys, --steps and --search-iters must be > 0 and --grid >= 3")
    if args.temperature <= 0 or args.search_temperature <= 0:
        parser.error("the temperatures must be > 0 (m)")
    bad = [s for s in args.scenes if s not in SCENES]
    if bad:
        parser.error(f"unknown scene(s) {', '.join(bad)}; valid scenes: {', '.join(SCENES)}")
    levels = args.risk_levels or list(risk_levels.LEVELS)
    if "risk" in args.parts:
        try:
            for level in levels:
                risk_levels.check_level(level)
        except ValueError as e:
            parser.error(f"--risk-levels: {e}")
    args.out.mkdir(parents=True, exist_ok=True)
    report = None
    if "sensitivity" in args.parts or "worst-case" in args.parts:
        report = differentiable_parts(parser, args)
    if "risk" in args.parts:
        risk = run_risk(args.checkpoints, args.scenes, args.out, levels, args.risk_steps, args.train_missing,
                        log=lambda line: print(line, flush=True))
        report = {**(report or {}), "risk_levels": risk}
    return report


# The arguments each part's results depend on. A rerun keeps (resumes) the results of a part it
# runs with the same arguments and starts the part afresh otherwise; a part it does not run is
# kept as it was, with its own arguments.
PART_ARGS = {"sensitivity": ("keys", "steps", "temperature", "grid", "checkpoints"),
             "worst_case": ("keys", "steps", "search_temperature", "search_iters", "no_sumo")}


def previous_report(path: pathlib.Path, args) -> dict:
    """The report to extend: the one at `path`, less each part that this run redoes."""
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        old = {}
    report = {"command": "python -m benchmarks.ablations", "part_args": {}, "sensitivity": {}, "worst_case": {}}
    for part, fields in PART_ARGS.items():
        now = {f: str(getattr(args, f)) for f in fields}
        before = old.get("part_args", {}).get(part)
        if part.replace("_", "-") not in args.parts and before is not None:
            report["part_args"][part], report[part] = before, old.get(part, {})
            continue
        report["part_args"][part] = now
        if before == now:
            report[part] = old.get(part, {})
    return report


def differentiable_parts(parser, args) -> dict:
    """The sensitivity and worst-case parts of `main` (those in args.parts)."""
    path = args.out / "ablations.json"
    report = previous_report(path, args)
    keys = jax.random.split(jax.random.PRNGKey(0), args.keys)
    for scene in args.scenes:
        env = make(scene)
        params = env.make_params(difficulty=5, smooth=True, temperature=args.temperature)
        search = env.make_params(difficulty=5, smooth=True, temperature=args.search_temperature)
        hard = env.make_params(difficulty=5)
        names = args.policies or list(PLANNERS) + [a for a in AGENTS if policy_path(args.checkpoints, scene, a).exists()]
        unknown = [n for n in names if n not in PLANNERS + AGENTS]
        if unknown:
            parser.error(f"unknown policy {', '.join(unknown)}; valid: {', '.join(PLANNERS + AGENTS)}")
        done = report["sensitivity"].setdefault(scene, {})
        for name in names if "sensitivity" in args.parts else ():
            if name in done:
                print(f"{scene:20s} {name:12s} sensitivity: kept from {path}")
                continue
            act = policy_act(name, env, params, args.checkpoints)
            row = sensitivity(env, params, hard, act, keys, args.steps, args.grid, hard_obs=name in PLANNERS)
            report["sensitivity"][scene][name] = row
            print(f"{scene:20s} {name:12s} return {row['smooth_return']:7.2f} survival {row['smooth_survival']:.3f} | "
                  + ", ".join(f"d/d{n} {v:+.2f} (grid {row['grid'][n]['d_return']:+.2f})" for n, v in row["d_return"].items())
                  + f" | gradient {row['seconds']['gradient_pass']:.3f} s, grid {row['seconds']['grid_sweep']:.3f} s",
                  flush=True)
            atomic_write(path, json.dumps(report, indent=2))
        done = report["worst_case"].setdefault(scene, {})
        for name in [n for n in names if n in PLANNERS] if "worst-case" in args.parts else ():
            if name in done:
                print(f"{scene:20s} {name:12s} worst case: kept from {path}")
                continue
            act = policy_act(name, env, params, args.checkpoints)
            wc = worst_case(env, search, hard, act, args.steps, args.keys, args.search_iters)
            if wc is None:
                print(f"{scene:20s} {name:12s} worst case: it survives no episode of the default scene")
                continue
            key, values = wc.pop("key"), wc.pop("values")
            if not args.no_sumo:
                wc["sumo"] = verify_in_sumo(scene, hard, values, key, name, args.steps)
            png = args.out / f"worst_case_{scene}_{name}.png"
            render_collision(png, env, hard, values, key, act, args.steps)
            wc["png"] = str(png)
            report["worst_case"][scene][name] = wc
            print(f"{scene:20s} {name:12s} worst case: smooth survival {wc['smooth_survival_trace'][0]:.3f} -> "
                  f"{wc['smooth_survival_trace'][-1]:.3f}; hard survival {wc['hard_survival_at_start']:.0f} -> "
                  f"{wc['hard_survival_found']:.0f}; random scenes collide {wc['random_hard_collision_pct']:.0f}%"
                  + (f"; SUMO collision {wc['sumo']['collision']}" if wc.get("sumo") else ""), flush=True)
            atomic_write(path, json.dumps(report, indent=2))
    if "sensitivity" in args.parts:
        plot_sensitivity(args.out / "ablation_sensitivity.png", report["sensitivity"])
    atomic_write(path, json.dumps(report, indent=2))
    print(f"wrote {path}" + (f" and {args.out / 'ablation_sensitivity.png'}" if "sensitivity" in args.parts else ""))
    return report


if __name__ == "__main__":
    main()
