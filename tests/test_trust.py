"""Results a user can trust: the main job computes what it prints (fresh folders, records reused
only when asked and only when everything that made them is the same), nothing shipped is
overwritten by accident, one writer per output folder, a study supervisor takes its runs with it,
damaged records and indexes are refused with their place named, and no option is abbreviated."""
import json
import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest
from conftest import refused

from benchmarks import eval_sumo, study, sumo_gap
from jaxocc.files import LOCK_NAME, FolderLock, FolderLockedError
from sumo_bridge import evaluation

ROOT = pathlib.Path(__file__).resolve().parents[1]
TINY_STUDY = ["--scenes", "curved_road", "--steps", "2000", "--set", "num_envs=2", "--checkpoint-every", "500",
              "--eval-steps", "200", "--no-progress", "--poll", "0.2"]


def _holder(folder: pathlib.Path):
    """Another live process that holds FOLDER's lock until killed (jaxocc/files.py loaded alone:
    it needs only the standard library, so the holder starts at once)."""
    proc = subprocess.Popen([sys.executable, "-c", (
        "import importlib.util, time\n"
        f"spec = importlib.util.spec_from_file_location('files', {str(ROOT / 'jaxocc' / 'files.py')!r})\n"
        "files = importlib.util.module_from_spec(spec)\nspec.loader.exec_module(files)\n"
        f"files.FolderLock({str(folder)!r}, 'the holder').acquire()\nprint('held', flush=True)\ntime.sleep(600)\n")],
        cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


# ------------------------------------------------------------------ one writer per folder
def test_a_second_writer_is_refused_naming_the_first_and_a_stale_lock_is_taken_over(tmp_path, capsys):
    holder = _holder(tmp_path / "out")
    try:
        with pytest.raises(FolderLockedError, match=f"pid {holder.pid}: the holder"):
            FolderLock(tmp_path / "out", "me").acquire()
    finally:
        holder.kill()
        holder.wait()
    # The holder was killed hard: its lock file is left, and is stale.
    assert (tmp_path / "out" / LOCK_NAME).exists()
    with FolderLock(tmp_path / "out", "me") as lock:
        assert "taking over the stale lock" in capsys.readouterr().err
        assert f"pid={os.getpid()}" in lock.path.read_text()
    assert not (tmp_path / "out" / LOCK_NAME).exists()  # released


def test_train_eval_sumo_and_study_refuse_a_folder_another_process_writes(tmp_path, capsys):
    from jaxocc.training import cli

    out = tmp_path / "out"
    holder = _holder(out)
    try:
        err = refused(cli.main, ["--agent", "dqn", "--out", str(out), "--steps", "100", "--no-progress"], capsys)
        assert f"being written by another process (pid {holder.pid}" in err
        err = refused(eval_sumo.main, ["--agents", "fixed", "--episodes", "1", "--out", str(out), "--no-progress"],
                      capsys)
        assert f"pid {holder.pid}" in err
        err = refused(study.main, ["--agents", "dqn", "--seeds", "1", "--out", str(out), *TINY_STUDY], capsys)
        assert f"pid {holder.pid}" in err
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]  # nothing written
    finally:
        holder.kill()
        holder.wait()


# ------------------------------------------------------------------ the main job's records
def test_the_main_job_writes_to_a_fresh_folder_and_reuses_only_when_asked(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ns = type("Args", (), dict(out=None, resume=False))
    options = {"agents": ["fixed"], "episodes": 3}
    first, why = eval_sumo.output_folder(ns, options)
    assert first.parent == pathlib.Path("runs/eval_sumo") and "fresh folder" in why
    first.mkdir(parents=True)
    (first / "run.json").write_text(json.dumps({"options": options}))
    (first / "episodes.jsonl").write_text("")
    second, _ = eval_sumo.output_folder(ns, options)
    assert second != first  # a plain rerun computes again
    ns.resume = True
    assert eval_sumo.output_folder(ns, options)[0] == first  # --resume: the newest run of the same options
    with pytest.raises(ValueError, match="no earlier run of these options"):
        eval_sumo.output_folder(ns, {"agents": ["aware"], "episodes": 3})
    # --out naming a folder: the same run resumes; another run's folder needs --resume.
    ns.out, ns.resume = first, False
    assert "same run" in eval_sumo.output_folder(ns, options)[1]
    with pytest.raises(ValueError, match=r"other options \(episodes: there 3, now 5\); pass --resume"):
        eval_sumo.output_folder(ns, {"agents": ["fixed"], "episodes": 5})
    (first / "run.json").unlink()  # a folder of results from before run.json (the committed ones)
    with pytest.raises(ValueError, match="without a run.json"):
        eval_sumo.output_folder(ns, options)
    ns.resume = True
    assert "--resume" in eval_sumo.output_folder(ns, options)[1]


def test_the_fingerprint_changes_with_the_layout_params_code_and_version(tmp_path, monkeypatch):
    crossing = evaluation.fingerprint("pedestrian_crossing", 5)
    assert crossing == evaluation.fingerprint("pedestrian_crossing", 5)
    assert crossing != evaluation.fingerprint("pedestrian_crossing", 4)  # other params
    assert crossing != evaluation.fingerprint("curved_road", 5)
    # A copy of the fingerprinted code with the scenes' layout edited (one pedestrian fewer).
    for folder in evaluation.FINGERPRINTED:
        shutil.copytree(ROOT / folder, tmp_path / folder)
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    monkeypatch.setattr(evaluation, "ROOT", tmp_path)
    evaluation.fingerprint.cache_clear()
    try:
        assert evaluation.fingerprint("pedestrian_crossing", 5) == crossing  # the same code and version
        # Words alone (a comment, a docstring) are not code: the same fingerprint.
        actors = tmp_path / "jaxocc/sim/actors.py"
        text = actors.read_text()
        actors.write_text(text.replace('"""', '"""Reworded. ', 1).replace("\nRUN_OUT", "\n# a new comment\nRUN_OUT", 1))
        assert actors.read_text() != text
        evaluation.fingerprint.cache_clear()
        assert evaluation.fingerprint("pedestrian_crossing", 5) == crossing
        scenes = tmp_path / "jaxocc/sim/scenes.py"
        scenes.write_text(scenes.read_text() + "\nN_PEDESTRIANS_EDITED = 1\n")
        evaluation.fingerprint.cache_clear()
        edited = evaluation.fingerprint("pedestrian_crossing", 5)
        assert edited != crossing
        # The version in pyproject.toml, which CHANGELOG.md describes, is part of it too.
        pyproject = tmp_path / "pyproject.toml"
        version = evaluation.jaxocc_version()
        pyproject.write_text(pyproject.read_text().replace(f'version = "{version}"', 'version = "99.0.0"'))
        evaluation.fingerprint.cache_clear()
        assert evaluation.jaxocc_version() == "99.0.0" and evaluation.fingerprint("pedestrian_crossing", 5) != edited
    finally:
        monkeypatch.undo()
        evaluation.fingerprint.cache_clear()
    assert evaluation.fingerprint("pedestrian_crossing", 5) == crossing


def test_code_of_cuts_comments_and_docstrings_and_keeps_the_code():
    src = ('"""Module doc, \u00b1 1 m."""\nimport x  # a comment\n\n\ndef f(a):\n    """Doc\n    \u00e9 more."""\n'
           '    s = "# not a comment"\n    if a:\n        return 1  # c\n    return f"{a}#"\n')
    assert evaluation.code_of(src) == ('import x\ndef f(a):\n    s = "# not a comment"\n    if a:\n        return 1\n'
                                       '    return f"{a}#"')
    reworded = src.replace("Doc", "Reworded, longer doc").replace("# a comment", "# another")
    assert evaluation.code_of(reworded) == evaluation.code_of(src)
    assert evaluation.code_of(src.replace("return 1", "return 2")) != evaluation.code_of(src)
    # indentation is code: moving a statement out of its block changes it
    moved = src.replace("    if a:\n        return 1  # c\n", "    if a:\n        pass\n    return 1\n")
    assert evaluation.code_of(moved) != evaluation.code_of(src)


def test_the_version_is_unknown_outside_a_checkout_and_an_install(tmp_path, monkeypatch):
    monkeypatch.setattr(evaluation, "ROOT", tmp_path)  # no pyproject.toml

    def not_installed(name):
        raise evaluation.importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(evaluation.importlib.metadata, "version", not_installed)
    assert evaluation.jaxocc_version() == "unknown"


def _table(cells):
    table = {}
    for scene, name, seed in cells:
        table.setdefault(scene, {}).setdefault(name, {"per_seed": []})["per_seed"].append({"seed": seed})
    return table


def test_a_subset_table_never_replaces_a_fuller_one(tmp_path):
    full = _table([("curved_road", "fixed", None), ("curved_road", "dqn", 0), ("pedestrian_crossing", "dqn", 0)])
    assert eval_sumo.table_path(tmp_path, full) == (tmp_path / "table1_sumo.json", "")
    (tmp_path / "table1_sumo.json").write_text(json.dumps({"table": full}))
    assert eval_sumo.table_path(tmp_path, full)[0] == tmp_path / "table1_sumo.json"  # the same rows: replaced
    bigger = _table([("curved_road", "fixed", None), ("curved_road", "dqn", 0), ("pedestrian_crossing", "dqn", 0),
                     ("curved_road", "dqn", 1)])
    assert eval_sumo.table_path(tmp_path, bigger)[0] == tmp_path / "table1_sumo.json"
    subset = _table([("curved_road", "fixed", None)])
    path, note = eval_sumo.table_path(tmp_path, subset)
    assert path.name.startswith("table1_sumo.") and path.name != "table1_sumo.json"
    assert "has 2 of its 3 rows that this run (1 rows) lacks: it is kept" in note
    (tmp_path / "table1_sumo.json").write_text("[1, 2")  # not a table: kept too
    assert eval_sumo.table_path(tmp_path, full)[0] != tmp_path / "table1_sumo.json"


def test_eval_sumo_refuses_a_missing_checkpoints_folder(tmp_path, capsys):
    err = refused(eval_sumo.main, ["--checkpoints", str(tmp_path / "nowhere"), "--out", str(tmp_path / "o"),
                                   "--no-progress"], capsys)
    assert f"--checkpoints {tmp_path / 'nowhere'} is not a folder" in err


@pytest.mark.slow
def test_the_main_job_runs_sumo_into_a_fresh_folder_and_a_changed_simulator_runs_again(tmp_path, monkeypatch, capsys):
    """In-process, the planners only (no checkpoints needed): a fresh folder per run, SUMO run
    each time; the same --out reuses; a changed fingerprint runs the episodes again."""
    monkeypatch.chdir(tmp_path)
    argv = ["--agents", "fixed", "--scenes", "curved_road", "--episodes", "2", "--workers", "1", "--no-progress"]
    first = eval_sumo.main(argv)
    out = capsys.readouterr().out
    assert first["sumo_episodes_run"] == 2 and "into runs/eval_sumo/" in out and "about" in out.splitlines()[0]
    folder = pathlib.Path(out.split("into ", 1)[1].split("/ (", 1)[0])
    second = eval_sumo.main(argv)
    assert second["sumo_episodes_run"] == 2  # not reused without asking
    again = eval_sumo.main(argv + ["--out", str(folder)])
    assert again["sumo_episodes_run"] == 0 and again["table"] == first["table"]
    monkeypatch.setattr(evaluation, "fingerprint", lambda scene, difficulty: "another-simulator")
    changed = eval_sumo.main(argv + ["--out", str(folder)])
    assert changed["sumo_episodes_run"] == 2 and "their fingerprint differs" in capsys.readouterr().out
    records = evaluation.read_records(folder / "episodes.jsonl")
    assert len(records) == 4 and {r["fingerprint"] for r in records} >= {"another-simulator"}


@pytest.mark.slow
def test_sigterm_stops_eval_sumo_quietly_and_it_resumes(tmp_path):
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "benchmarks.eval_sumo", "--agents", "fixed", "aware", "--scenes", "curved_road",
           "--episodes", "6", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    jsonl = out / "episodes.jsonl"
    deadline = time.time() + 300
    while time.time() < deadline and not (jsonl.exists() and jsonl.read_text().count("\n") >= 2):
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err and "BrokenPipe" not in err, err
    assert f"rerun with --out {out} to resume" in err
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    keys = [evaluation.record_key(r) for r in evaluation.read_records(jsonl)]
    assert len(keys) == len(set(keys)) == 12


# ------------------------------------------------------------------ damaged records
def _record(episode=0, **over):
    rec = {"name": "fixed", "policy": "fixed", "policy_sha256": "", "fingerprint": "f", "scene": "curved_road",
           "difficulty": 5, "seed": 0, "episode": episode, "return": 1.0, "length": 1, "collision": False,
           "success": True, "truncated": True, "rewards": [1.0], "speeds": [10.0], "accels": [0.0]}
    return {**rec, **over}


@pytest.mark.parametrize("line, message", [
    ("{not json", "line 2 is not JSON"),
    (json.dumps([1, 2]), "line 2 is not a record (a JSON list"),
    (json.dumps({k: v for k, v in _record(1).items() if k != "rewards"}), "line 2 is not a record: it has no 'rewards'"),
    (json.dumps(_record(1, collision="no")), "'collision' is 'no'"),
    (json.dumps(_record(1, length=3)), "1 rewards for length 3"),
])
def test_a_damaged_middle_record_is_refused_with_its_line(tmp_path, capsys, line, message):
    jsonl = tmp_path / "episodes.jsonl"
    jsonl.write_text("\n".join([json.dumps(_record(0)), line, json.dumps(_record(2))]) + "\n")
    with pytest.raises(evaluation.RecordsError, match=re.escape(message)):
        evaluation.read_records(jsonl)
    err = refused(sumo_gap.main, ["--records", str(jsonl), "--out", str(tmp_path / "g.json")], capsys)
    assert message in err and "delete or repair that line" in err
    (tmp_path / "run.json").write_text("{}")
    err = refused(eval_sumo.main, ["--agents", "fixed", "--scenes", "curved_road", "--episodes", "3", "--resume",
                                   "--out", str(tmp_path), "--no-progress"], capsys)
    assert message in err
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_torn_last_line_is_still_dropped(tmp_path):
    jsonl = tmp_path / "episodes.jsonl"
    jsonl.write_text(json.dumps(_record(0)) + "\n" + '{"name": "fixed", "tor')
    assert [r["episode"] for r in evaluation.read_records(jsonl)] == [0]


def test_sumo_gap_skips_records_of_another_simulator(tmp_path):
    jsonl = tmp_path / "episodes.jsonl"
    jsonl.write_text(json.dumps(_record(0, fingerprint="0123456789abcdef")) + "\n")
    [row] = sumo_gap.main(["--records", str(jsonl), "--out", str(tmp_path / "g.json")])
    assert "made by another simulator, harness or SUMO version (fingerprint 0123456789abcdef" in row["skipped"]


# ------------------------------------------------------------------ the study
def _shipped(dest, steps):
    folder = dest / "curved_road" / "dqn" / "seed0"
    folder.mkdir(parents=True)
    config = {"agent": "dqn", "scenario": "curved_road", "steps": steps, "seeds": 1, "seed": 0, "chunk": 250,
              "checkpoint_every": 50000, "settings": {"updates_per_step": 2}}
    (folder / "run.json").write_text(json.dumps({"config": config}))
    (folder / "eval.json").write_text(json.dumps({"steps_per_seed": 10000, "summary": {}}))
    (folder / study.POLICY).write_bytes(b"a shipped 500k-step policy")
    return folder


def test_ship_refuses_to_overwrite_a_run_of_another_budget(tmp_path, capsys):
    dest = tmp_path / "checkpoints"
    folder = _shipped(dest, 500_000)
    argv = ["--agents", "dqn", "--seeds", "1", "--out", str(tmp_path / "s"), "--ship", str(dest), *TINY_STUDY]
    err = refused(study.main, argv, capsys)
    assert f"{folder} holds a run of steps 500000 (this study: 2000)" in err and "--overwrite" in err
    # written before 0.5.0 (no loop record): its 16 envs and 2 updates per vector step against this study's
    assert "num_envs 16 (this study: 2); updates_per_step 2 (this study: 4)" in err
    assert (folder / study.POLICY).read_bytes() == b"a shipped 500k-step policy"
    assert not (tmp_path / "s" / "study.json").exists()  # refused before anything trains
    # --overwrite passes that check (and then stops at a lock another process holds).
    holder = _holder(tmp_path / "s")
    try:
        err = refused(study.main, argv + ["--overwrite"], capsys)
        assert "being written by another process" in err and "would overwrite" not in err
    finally:
        holder.kill()
        holder.wait()


def test_a_study_folder_or_shipped_run_from_before_0_5_keeps_its_ratio(tmp_path, capsys):
    """A study index and a shipped run written when a driving run's default was 1 update per
    vector step (no loop record) are the same grid as `--set updates_per_step=1` today, and not
    as today's default (4): the folder is refused, naming the ratio, rather than mixing budgets."""
    out, dest = tmp_path / "s", tmp_path / "shipped"
    out.mkdir()
    old = {"agents": ["dqn"], "scenes": ["curved_road"], "seeds": [0], "steps": 2000, "settings": {"num_envs": 2},
           "eval_steps": 200, "checkpoint_every": 500}
    (out / "study.json").write_text(json.dumps({"grid": old, "runs": []}))
    argv = ["--agents", "dqn", "--seeds", "1", "--out", str(out), *TINY_STUDY]
    err = refused(study.main, argv, capsys)
    assert "holds a study of a different grid (updates_per_step (curved_road): folder 1, now 4)" in err
    folder = _shipped(dest, 2000)  # a shipped run of this grid at 1 update per vector step, 0.4.0's record
    config = json.loads((folder / "run.json").read_text())["config"]
    (folder / "run.json").write_text(json.dumps({"config": dict(config, checkpoint_every=500,
                                                               settings={"num_envs": 2})}))
    (folder / "eval.json").write_text(json.dumps({"steps_per_seed": 200, "summary": {}}))
    err = refused(study.main, argv + ["--ship", str(dest)], capsys)
    assert "different grid" in err
    holder = _holder(out)  # with the ratio spelled out the grid and the shipped run match: on to the lock
    try:
        err = refused(study.main, argv + ["--ship", str(dest), "--set", "updates_per_step=1"], capsys)
        assert "being written by another process" in err and "different grid" not in err
    finally:
        holder.kill()
        holder.wait()
    grid = study.grid_of(study.make_parser().parse_args(argv + ["--set", "updates_per_step=1"]))
    task = study.Task("dqn", "curved_road", 0, out / "curved_road" / "dqn" / "seed0")
    assert study.shipped_difference(task, grid, folder) is None
    grid = study.grid_of(study.make_parser().parse_args(argv))
    assert study.shipped_difference(task, grid, folder) == "updates_per_step 1 (this study: 4)"


def test_a_damaged_study_index_or_evaluation_is_named_not_a_traceback(tmp_path, capsys):
    out = tmp_path / "s"
    out.mkdir()
    (out / "study.json").write_text("[1, 2, 3]")
    err = refused(study.main, ["--agents", "dqn", "--seeds", "1", "--out", str(out), *TINY_STUDY], capsys)
    assert f"{out / 'study.json'} is not a study index" in err
    (out / "study.json").write_text(json.dumps({"grid": [1]}))
    assert "is not a study index" in refused(study.main, ["--agents", "dqn", "--seeds", "1", "--out", str(out),
                                                          *TINY_STUDY], capsys)
    task = study.Task("dqn", "curved_road", 0, tmp_path / "run")
    task.folder.mkdir()
    (task.folder / study.POLICY).write_bytes(b"x")
    (task.folder / "eval.json").write_text("")  # an empty evaluation: evaluated again
    grid = {"steps": 2000, "checkpoint_every": 500, "settings": {}, "eval_steps": 200}
    assert "jaxocc.evaluate" in study.next_command(task, grid)
    study.write_index(tmp_path, grid, [task])
    assert "evaluation" not in json.loads((tmp_path / "study.json").read_text())["runs"][0]


def test_a_bad_poll_or_too_short_an_evaluation_is_refused_before_anything_trains(tmp_path, capsys):
    err = refused(study.main, ["--agents", "dqn", "--seeds", "1", "--out", str(tmp_path / "s"), *TINY_STUDY[:-2],
                               "--poll", "-1"], capsys)
    assert "--poll must be > 0" in err
    err = refused(study.main, ["--agents", "dqn", "--seeds", "1", "--out", str(tmp_path / "s"), *TINY_STUDY,
                               "--eval-steps", "39"], capsys)
    assert "--eval-steps 39 is shorter than one episode of curved_road (its time limit is 40 steps)" in err
    assert not (tmp_path / "s").exists()


def _wait_for_run(folder: pathlib.Path, timeout=300) -> int:
    """The pid of the training process that holds FOLDER's lock, once it does."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            text = (folder / LOCK_NAME).read_text()
            return int(text.split("pid=", 1)[1].split()[0])
        except (OSError, IndexError, ValueError):
            time.sleep(0.2)
    raise AssertionError(f"no run started in {folder}")


def _gone(pid: int, timeout=60) -> bool:
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.2)
    return False


@pytest.mark.slow
def test_a_supervisor_that_fails_stops_its_runs_and_marks_them(tmp_path, monkeypatch):
    """An error of the supervisor's own (here: its progress reader fails once a run is going)
    stops the running training and marks it stopped."""
    out = tmp_path / "s"
    seen = []

    def failing_progress(task):
        if task.status == "running":
            seen.append(_wait_for_run(task.folder))
            raise RuntimeError("the supervisor broke")

    monkeypatch.setattr(study, "read_progress", failing_progress)
    with pytest.raises(RuntimeError, match="the supervisor broke"):
        study.main(["--agents", "dqn", "--seeds", "1", "--jobs", "1", "--out", str(out), *TINY_STUDY])
    assert seen and _gone(seen[0])
    assert [r["status"] for r in json.loads((out / "study.json").read_text())["runs"]] == ["stopped"]
    assert not (out / LOCK_NAME).exists()


@pytest.mark.slow
def test_a_killed_supervisor_takes_its_runs_with_it(tmp_path):
    out = tmp_path / "s"
    proc = subprocess.Popen([sys.executable, "-m", "benchmarks.study", "--agents", "dqn", "--seeds", "1", "--jobs", "1",
                             "--out", str(out), *TINY_STUDY], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    child = _wait_for_run(out / "curved_road" / "dqn" / "seed0")
    proc.kill()  # SIGKILL: no handler runs in the supervisor
    proc.wait()
    assert _gone(child), f"the training process {child} outlived its supervisor"


# ------------------------------------------------------------------ abbreviated options
def _mains():
    from benchmarks import (ablations, budget, claims, cliffwalk, figures, incentives, initial_speed, table1,
                            throughput, train_speed, values)
    from jaxocc.evaluation import demo, evaluate
    from jaxocc.training import cli
    return {"jaxocc": (demo.main, "--difficult"), "jaxocc.train": (cli.main, "--agen"),
            "jaxocc.evaluate": (evaluate.main, "--polic"), "eval_sumo": (eval_sumo.main, "--seed"),
            "study": (study.main, "--agent"), "sumo_gap": (sumo_gap.main, "--record"),
            "table1": (table1.main, "--checkpoint"), "claims": (claims.main, "--sum"),
            "figures": (figures.main, "--checkpoint"), "ablations": (ablations.main, "--part"),
            "budget": (budget.main, "--ou"), "cliffwalk": (cliffwalk.main, "--ou"),
            "incentives": (incentives.main, "--ou"), "initial_speed": (initial_speed.main, "--ou"),
            "throughput": (throughput.main, "--device"), "train_speed": (train_speed.main, "--familie"),
            "values": (values.main, "--ou")}


def test_no_command_takes_an_abbreviated_option(capsys):
    for name, (main, abbreviation) in _mains().items():
        err = refused(main, [abbreviation, "1"], capsys)
        assert "unrecognized arguments" in err or "expected one argument" in err or "required" in err, (name, err)
        assert abbreviation in err or "required" in err, (name, err)


def test_a_table1_of_fewer_seeds_never_replaces_the_fuller_one(tmp_path):
    from benchmarks import table1
    from jaxocc.evaluation.table import parse_seeds

    shutil.copy(ROOT / "benchmarks/results/table1_jax.json", tmp_path / "table1_jax.json")
    every = table1.planned_rows(ROOT / "checkpoints", "all")
    assert table1.table_path(tmp_path, every) == (tmp_path / "table1_jax.json", "")  # the whole grid: replaced
    path, note = table1.table_path(tmp_path, table1.planned_rows(ROOT / "checkpoints", parse_seeds(["0"])))
    assert path.parent == tmp_path and path.name.startswith("table1_jax.") and path.name != "table1_jax.json"
    assert "that this run lacks: it is kept" in note
