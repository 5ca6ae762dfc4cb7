"""How fast does each agent family train? Seconds per update and env steps/s, both scenes.

    python -m benchmarks.train_speed [--families dqn sac] [--chunks 3] [--out DIR] [--compare-seeds N]
        [--updates-per-step 1 [2 4 ...]] [--baseline REV [--rounds 2]] [--variant KEY=VALUE ...]
        [--set KEY=VALUE ...]

For each family (its representative agent: qr-dqn, qr-sac; the other agents of a family differ
only in the value and target, which cost the same) and scene: builds the default run of
`python -m jaxocc.train` (one seed), compiles it, times `--chunks` chunks of 250 vector steps
after the compiled first one, and prints env-steps/s, updates/s and the projected time of a
500k-step run. Writes DIR/train_speed.json. `--updates-per-step K ...` times each update ratio
(K gradient updates per vector step of 16 envs; default 1, set explicitly, though a driving
run's default is 4 since 0.5.0, so that figures and `--baseline` revisions compare at one ratio)
side by side, the cost of a larger training budget.

Each result also holds the seconds per update: `update_ms`, the agent's update alone (a
`lax.scan` of `UPDATE_TIMES` updates on batches sampled from the filled buffer), and
`ms_per_update`, a chunk's time over its updates (the env step, acting and storage included);
both in wall and in CPU time (`*_cpu`, the process's CPU seconds: steadier on a shared core).

`--baseline REV` times the code at git revision REV (its `jaxocc` package, exported by `git
archive`) beside the working tree's, in one run: for each family and scene, `--rounds`
alternating child processes of each (this benchmark's own code, on the processes' core; pin the
run with `taskset -c 1 python -m benchmarks.train_speed ...`), the best of each kept; prints the
ratio old / new of the seconds per update, writes both under "baseline" in the JSON.

`--variant KEY=VALUE` (repeatable) also times the default run with those settings (as
`jaxocc.train --set`, e.g. `--variant critic_encoder=shared --families sac`) after the default
one, in the same process, and prints the ratio of the update's time, default / variant. With
`--baseline REV` the variant is the working tree's side of the comparison instead: REV's default
run against the working tree's run with the variant (e.g. the first forms against today's forms
with a shared critic encoder, `--baseline efbf5ca^ --variant critic_encoder=shared`).

`--set KEY=VALUE` (repeatable) sets every timed run, both sides of a `--baseline` (whose
revision must know the setting) and the variant's default.

`--compare-seeds N` also measures the two ways to train N seeds on this machine side by side: one
program with the N seeds vmapped (`jaxocc.train --seeds N`, all cores), and N separate
processes of one seed each, run at once, each pinned to its core (as `benchmarks.study` runs
them); env-steps/s summed over the seeds.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import shutil
import subprocess
import sys
import tempfile
import time

import jax

import jaxocc
from jaxocc.training import RunConfig
from jaxocc.training.config import parse_settings
from jaxocc.training import buffer as replay
from jaxocc.training.run import Run

DEFAULT_OUT = pathlib.Path("benchmarks/results")
AGENT_OF_FAMILY = {"dqn": "qr-dqn", "sac": "qr-sac"}
PAPER_STEPS = 500_000
UPDATE_TIMES = 50  # updates per timing of the agent's update alone
ROOT = pathlib.Path(__file__).resolve().parents[1]


def measure(agent: str, scenario: str, chunks: int, seeds: int = 1, updates_per_step: int = 1,
            variant: tuple = ()) -> dict:
    """Env-steps/s (summed over `seeds` vmapped seeds) of the default run at `updates_per_step`
    per vector step (set explicitly, so that a revision of another default times the same work),
    with the (key, value) settings of `variant`, after its compile."""
    settings = tuple(sorted({"updates_per_step": updates_per_step, **dict(variant)}.items()))
    run = Run(RunConfig(agent=agent, scenario=scenario, steps=PAPER_STEPS, seeds=seeds, settings=settings).validate())
    start = time.perf_counter()
    ts = run.init()
    ts, m = run.train_chunk(ts)  # compiles; also fills the buffer past learning_starts
    jax.block_until_ready(m)
    compile_s = time.perf_counter() - start
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(chunks):
        ts, m = run.train_chunk(ts)
    jax.block_until_ready(m)
    seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - cpu
    env_steps = seeds * chunks * run.steps_per_chunk
    updates = seeds * chunks * run.cfg.chunk * run.loop.cfg.updates_per_step
    update_s, update_cpu_s = time_update(run, ts) if seeds == 1 else (float("nan"), float("nan"))
    return {
        "agent": agent, "scenario": scenario, "seeds": seeds, "num_envs": run.loop.cfg.num_envs,
        "variant": dict(variant),
        "batch_size": run.loop.cfg.batch_size, "updates_per_step": run.loop.cfg.updates_per_step,
        "env_steps_per_s": env_steps / seconds, "updates_per_s": updates / seconds,
        "ms_per_update": 1e3 * seconds / updates, "ms_per_update_cpu": 1e3 * cpu_seconds / updates,
        "update_ms": 1e3 * update_s, "update_ms_cpu": 1e3 * update_cpu_s,
        "first_chunk_with_compile_s": compile_s,
        "projected_500k_minutes": PAPER_STEPS / (env_steps / seconds / seeds) / 60 + compile_s / 60,
    }


def time_update(run: Run, ts, repeats: int = 3):
    """Seconds (wall, CPU) of one agent update alone, the best of `repeats` timings of a compiled
    `lax.scan` of UPDATE_TIMES updates on batches sampled from the run's buffer (one seed)."""
    ts = jax.tree.map(lambda x: x[0], ts)  # the run's seed axis
    loop = run.loop

    def update(state, key):
        k_sample, k_update = jax.random.split(key)
        batch = replay.sample(ts.buffer, k_sample, loop.cfg.batch_size)
        batch = dict(batch, obs=loop.decode(batch["obs"]), next_obs=loop.decode(batch["next_obs"]))
        return loop.agent.update(state, batch, k_update)

    keys = jax.random.split(jax.random.PRNGKey(0), UPDATE_TIMES)
    updates = jax.jit(lambda state: jax.lax.scan(update, state, keys)[1])
    jax.block_until_ready(updates(ts.agent))
    best = (float("inf"), float("inf"))
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        jax.block_until_ready(updates(ts.agent))
        best = min(best, (time.perf_counter() - start, time.process_time() - cpu))
    return best[0] / UPDATE_TIMES, best[1] / UPDATE_TIMES


def resolve_commit(rev: str) -> str:
    """The full hash of git revision `rev` of this clone; BaselineError if it names no commit."""
    parsed = subprocess.run(["git", "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}"], capture_output=True,
                            text=True, cwd=ROOT)
    if parsed.returncode:
        raise BaselineError(f"--baseline {rev!r} is not a commit of this clone (a shallow clone lacks old ones: "
                            "git fetch --unshallow)")
    return parsed.stdout.strip()


def export_revision(rev: str, into: pathlib.Path) -> pathlib.Path:
    """The `jaxocc` package at git revision `rev`, extracted under `into`: a PYTHONPATH entry."""
    archive = subprocess.run(["git", "archive", rev, "jaxocc"], check=True, capture_output=True, cwd=ROOT).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


class BaselineError(RuntimeError):
    """A --baseline comparison that cannot run: an unknown revision, or a timing child's error."""


def set_args(settings: tuple) -> list[str]:
    """(key, value) settings -> this benchmark's `--set KEY=VALUE` arguments."""
    return [arg for key, value in settings for arg in ("--set", f"{key}={value}")]


def child_measure(family: str, scenario: str, chunks: int, out: pathlib.Path, pythonpath: str,
                  settings: tuple = ()) -> dict:
    """`measure` with the (key, value) `settings` in a child process whose `jaxocc` is the one
    first on `pythonpath` (run from `out`, so that no `jaxocc` in the working directory comes first)."""
    out.mkdir(parents=True)
    env = dict(os.environ, PYTHONPATH=pythonpath)
    child = subprocess.run([sys.executable, "-m", "benchmarks.train_speed", "--families", family, "--scenes",
                            scenario, "--chunks", str(chunks), "--out", str(out), *set_args(settings)],
                           env=env, cwd=out, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if child.returncode:
        sys.stderr.write(child.stderr)
        raise BaselineError(f"the timing of {family} on {scenario} with the jaxocc first on "
                            f"{pythonpath.split(os.pathsep)[0]} failed (exit {child.returncode}, its error above); "
                            "a --set that an older revision's jaxocc does not know is refused there")
    record = json.loads((out / "train_speed.json").read_text())
    return dict(record["results"][0], jaxocc=record["jaxocc"])


def against_baseline(families, scenes, chunks: int, rev: str, commit: str, rounds: int, old_settings: tuple = (),
                     new_settings: tuple = ()) -> list[dict]:
    """Old (revision `rev`, resolved to `commit`, with the (key, value) `old_settings`) against new
    (the working tree, with `new_settings`): per family and scene the best of `rounds` alternating
    child measurements of each; prints ms per update and the ratios."""
    root = str(ROOT)
    sides = {"old": old_settings, "new": new_settings}
    rows = []
    print(f"\nold: {rev} ({commit[:10]}) with {shown(sides['old'])}; new: the working tree with {shown(sides['new'])}",
          end="")
    print(f"\nagainst {rev}: {'agent':8s} {'scene':20s} {'update ms old':>13s} {'new':>6s} {'old/new':>7s} "
          f"{'(cpu)':>6s} {'vstep ms old':>12s} {'new':>6s} {'old/new':>7s} {'(cpu)':>6s}")
    with tempfile.TemporaryDirectory() as tmp:
        old_path = f"{export_revision(rev, pathlib.Path(tmp))}{os.pathsep}{root}"
        for fam in families:
            for scene in scenes:
                runs = {"old": [], "new": []}
                for i in range(rounds):
                    for form, path in (("old", old_path), ("new", root)):
                        out = pathlib.Path(tmp) / f"{fam}-{scene}-{form}{i}"
                        runs[form].append(child_measure(fam, scene, chunks, out, path, sides[form]))
                best = {form: {k: min(r[k] for r in rs) for k in ("update_ms", "update_ms_cpu", "ms_per_update",
                                                                  "ms_per_update_cpu")}
                        for form, rs in runs.items()}
                ratio = {k: best["old"][k] / best["new"][k] for k in best["old"]}
                rows.append({"agent": AGENT_OF_FAMILY[fam], "scenario": scene, "revision": rev, "commit": commit,
                             "rounds": rounds,
                             "old_settings": dict(sides["old"]), "new_settings": dict(sides["new"]),
                             "old": best["old"], "new": best["new"], "old_over_new": ratio,
                             "old_runs": runs["old"], "new_runs": runs["new"]})
                o, n = best["old"], best["new"]
                print(f"{'':9s} {AGENT_OF_FAMILY[fam]:8s} {scene:20s} {o['update_ms']:13.1f} {n['update_ms']:6.1f} "
                      f"{ratio['update_ms']:7.2f} {ratio['update_ms_cpu']:6.2f} {o['ms_per_update']:12.1f} "
                      f"{n['ms_per_update']:6.1f} {ratio['ms_per_update']:7.2f} {ratio['ms_per_update_cpu']:6.2f}",
                      flush=True)
    return rows


def shown(settings: tuple) -> str:
    """(key, value) settings as KEY=VALUE words ('the defaults' for none)."""
    return " ".join(f"{k}={v}" for k, v in settings) or "the defaults"


def separate_processes(family: str, scenario: str, chunks: int, n: int, settings: tuple = ()) -> float:
    """Env-steps/s summed over n one-seed processes (with the (key, value) `settings`) run at once,
    each pinned to one core."""
    cores = sorted(os.sched_getaffinity(0))
    with tempfile.TemporaryDirectory() as tmp:
        procs = []
        for i in range(n):
            pin = ["taskset", "-c", str(cores[i % len(cores)])] if shutil.which("taskset") else []
            procs.append(subprocess.Popen(pin + [sys.executable, "-m", "benchmarks.train_speed", "--families", family,
                                                 "--scenes", scenario, "--chunks", str(chunks), "--out", f"{tmp}/{i}",
                                                 *set_args(settings)],
                                          stdout=subprocess.DEVNULL))
        if any(p.wait() for p in procs):
            raise RuntimeError("a timing process failed")
        return sum(json.loads(pathlib.Path(f"{tmp}/{i}/train_speed.json").read_text())["results"][0]["env_steps_per_s"]
                   for i in range(n))


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--families", nargs="+", default=list(AGENT_OF_FAMILY), choices=list(AGENT_OF_FAMILY))
    parser.add_argument("--scenes", nargs="+", default=["pedestrian_crossing", "curved_road"])
    parser.add_argument("--chunks", type=int, default=3)
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    parser.add_argument("--updates-per-step", type=int, nargs="+", default=[1], metavar="K",
                        help="update ratios to time (updates per vector step of 16 envs)")
    parser.add_argument("--compare-seeds", type=int, default=0, metavar="N",
                        help="also time N vmapped seeds against N pinned one-seed processes")
    parser.add_argument("--baseline", metavar="REV",
                        help="also time the code at git revision REV against the working tree's, in child processes")
    parser.add_argument("--rounds", type=int, default=2, help="alternating child runs of each with --baseline")
    parser.add_argument("--variant", action="append", metavar="KEY=VALUE",
                        help="also time the default run with these settings (jaxocc.train's --set), side by side; "
                             "with --baseline, the working tree's side of the comparison")
    parser.add_argument("--set", action="append", dest="settings", metavar="KEY=VALUE",
                        help="settings of every timed run (both sides of --baseline)")
    args = parser.parse_args(argv)
    if args.rounds <= 0:
        parser.error("--rounds must be > 0")
    if args.chunks <= 0:
        parser.error("--chunks must be > 0")
    if args.compare_seeds < 0:
        parser.error("--compare-seeds must be >= 0")
    if min(args.updates_per_step) <= 0:
        parser.error("--updates-per-step must be > 0")
    if args.baseline and args.updates_per_step != [1]:
        parser.error("--baseline times 1 update per vector step on both sides: leave out --updates-per-step")
    try:
        settings, variant = parse_settings(args.settings), parse_settings(args.variant)
        with_variant = tuple(sorted({**dict(settings), **dict(variant)}.items()))
        for fam in args.families:
            for s in (settings, with_variant):  # the runs timed: a variant's settings with --set's
                RunConfig(agent=AGENT_OF_FAMILY[fam], settings=s).validate()
        commit = resolve_commit(args.baseline) if args.baseline else None
    except (ValueError, BaselineError) as e:
        parser.error(str(e))
    if "updates_per_step" in dict(settings) or "updates_per_step" in dict(variant):
        parser.error("the update ratio is --updates-per-step's, not a setting (with --baseline both sides run 1 "
                     "update per vector step)")
    results = []
    try:
        baseline = (against_baseline(args.families, args.scenes, args.chunks, args.baseline, commit, args.rounds,
                                     settings, with_variant) if args.baseline else [])
    except BaselineError as e:
        sys.exit(f"train_speed: {e}")
    print(f"\nthe working tree with {shown(with_variant if baseline else settings)}:"
          f"\n{'agent':8s} {'scene':20s} {'updates/vstep':>13s} {'env-steps/s':>12s} {'updates/s':>10s} "
          f"{'update ms':>10s} {'500k run (min)':>15s}")
    for fam in args.families:
        for scene in args.scenes:
            for k in args.updates_per_step:
                if baseline:  # the working tree's best child run
                    r = min(next(row for row in baseline if row["agent"] == AGENT_OF_FAMILY[fam] and
                                 row["scenario"] == scene)["new_runs"], key=lambda run: run["update_ms"])
                else:
                    r = measure(AGENT_OF_FAMILY[fam], scene, args.chunks, updates_per_step=k, variant=settings)
                results.append(r)
                print(f"{r['agent']:8s} {scene:20s} {k:13d} {r['env_steps_per_s']:12,.0f} {r['updates_per_s']:10,.0f} "
                      f"{r['update_ms']:10.1f} {r['projected_500k_minutes']:15.1f}", flush=True)
    variants = []
    if variant and not baseline:
        print(f"\nwith {shown(variant)}: {'agent':8s} {'scene':20s} {'update ms':>10s} {'default ms':>10s} {'default / it':>12s}")
        for fam in args.families:
            for scene in args.scenes:
                default = next(r for r in results if r["agent"] == AGENT_OF_FAMILY[fam] and r["scenario"] == scene)
                r = measure(AGENT_OF_FAMILY[fam], scene, args.chunks, variant=with_variant)
                variants.append(r)
                print(f"{'':6s} {r['agent']:8s} {scene:20s} {r['update_ms']:10.1f} {default['update_ms']:10.1f} "
                      f"{default['update_ms'] / r['update_ms']:12.2f}", flush=True)
    seeds = []
    if args.compare_seeds:
        n = args.compare_seeds
        print(f"\n{n} seeds: {'agent':8s} {'scene':20s} {'vmapped':>12s} {'separate':>12s}  (env-steps/s, all seeds)")
        for fam in args.families:
            for scene in args.scenes:
                vmapped = measure(AGENT_OF_FAMILY[fam], scene, args.chunks, seeds=n, variant=settings)["env_steps_per_s"]
                separate = separate_processes(fam, scene, args.chunks, n, settings)
                seeds.append({"agent": AGENT_OF_FAMILY[fam], "scenario": scene, "seeds": n,
                              "vmapped_env_steps_per_s": vmapped, "separate_env_steps_per_s": separate})
                print(f"{'':9s} {AGENT_OF_FAMILY[fam]:8s} {scene:20s} {vmapped:12,.0f} {separate:12,.0f}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "train_speed.json"
    path.write_text(json.dumps({"machine": platform.processor() or platform.machine(),
                                "jaxocc": str(pathlib.Path(jaxocc.__file__).parent),
                                "devices": [str(d) for d in jax.devices()],
                                "args": {"families": args.families, "scenes": args.scenes, "chunks": args.chunks,
                                         "settings": dict(settings), "variant": dict(variant),
                                         "baseline": args.baseline, "rounds": args.rounds},
                                "results": results,
                                "seeds_comparison": seeds, "baseline": baseline, "variants": variants}, indent=2))
    print(f"wrote {path}")
    return results


if __name__ == "__main__":
    main()
