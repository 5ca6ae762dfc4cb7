"""benchmarks.study: a grid of real (tiny) training runs, killed and resumed, a failed run beside
finished ones, bad input refused before anything trains, and the same grid on a local Ray."""
import json
import pathlib
import signal
import subprocess
import sys
import time

import pytest
from conftest import refused

from benchmarks import study

ROOT = pathlib.Path(__file__).resolve().parents[1]
# 2,000 env steps of 2 envs: four chunks of 500, a checkpoint after each. The trained runs are
# DQN's: the runner does not care which agent it trains, and DQN compiles fastest.
TINY = ["--scenes", "curved_road", "--steps", "2000", "--set", "num_envs=2", "--checkpoint-every", "500",
        "--eval-steps", "200", "--no-progress", "--poll", "0.2"]


def _study(*args, **kw):
    return subprocess.run([sys.executable, "-m", "benchmarks.study", *args], cwd=ROOT, capture_output=True,
                          text=True, **kw)


def _index(out):
    return json.loads((out / "study.json").read_text())


@pytest.mark.slow
def test_a_killed_study_resumes_and_never_trains_a_finished_run_twice(tmp_path):
    out = tmp_path / "s"
    args = ["--agents", "dqn", "--seeds", "2", "--jobs", "2", "--out", str(out), *TINY]
    proc = subprocess.Popen([sys.executable, "-m", "benchmarks.study", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ckpt = out / "curved_road" / "dqn" / "seed0" / "checkpoint.msgpack"
    deadline = time.time() + 600
    while not ckpt.exists() and time.time() < deadline:
        time.sleep(0.5)
    assert ckpt.exists(), "no checkpoint appeared"
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=120)
    assert proc.returncode == 130
    runs = _index(out)["runs"]
    assert {r["status"] for r in runs} <= {"stopped", "done", "trained"} and "stopped" in {r["status"] for r in runs}
    done = _study(*args)
    assert done.returncode == 0, done.stdout + done.stderr
    runs = _index(out)["runs"]
    assert [r["status"] for r in runs] == ["done", "done"]
    for r in runs:
        assert r["env_steps"] == 2000 and r["evaluation"]["steps"] > 0
        assert r["command"].startswith("python -m jaxocc.train --agent dqn --scenario curved_road --seed")
        steps = [json.loads(line)["env_steps"] for line in
                 (pathlib.Path(r["folder"]) / "metrics.jsonl").read_text().splitlines()]
        assert steps == [500, 1000, 1500, 2000]  # resumed from its checkpoint, no chunk twice
    log0 = (out / "curved_road" / "dqn" / "seed0" / "train.log").read_text()
    assert "--resume" in log0
    logs = {r["log"]: pathlib.Path(r["log"]).read_text() for r in runs}
    shipped = tmp_path / "ship"
    again = _study(*args, "--ship", str(shipped))  # everything finished: nothing runs, the runs are shipped
    assert again.returncode == 0 and "2 of 2 runs done" in again.stdout
    assert {k: pathlib.Path(k).read_text() for k in logs} == logs
    for k in (0, 1):
        files = sorted(p.name for p in (shipped / "curved_road" / "dqn" / f"seed{k}").iterdir())
        assert files == ["eval.json", "metrics.jsonl", "policy-seed0.msgpack", "run.json", "train.log"]
    # A fresh clone has the shipped runs but not the study folder: the same grid into a new --out
    # takes them back from --ship and trains nothing.
    fresh = tmp_path / "fresh"
    adopted = _study(*[a if a != str(out) else str(fresh) for a in args], "--ship", str(shipped))
    assert adopted.returncode == 0 and "2 of 2 runs done" in adopted.stdout, adopted.stdout + adopted.stderr
    assert adopted.stdout.count("shipped already: dqn/curved_road/seed") == 2
    assert not list(fresh.rglob("checkpoint.msgpack"))  # nothing trained
    for k in (0, 1):
        assert ((fresh / "curved_road" / "dqn" / f"seed{k}" / "policy-seed0.msgpack").read_bytes()
                == (shipped / "curved_road" / "dqn" / f"seed{k}" / "policy-seed0.msgpack").read_bytes())


@pytest.mark.slow
def test_a_failed_run_is_reported_with_its_log_and_the_others_finish(tmp_path):
    out = tmp_path / "s"
    args = ["--agents", "dqn", "--seeds", "2", "--jobs", "1", "--out", str(out), *TINY]
    bad = out / "curved_road" / "dqn" / "seed1"
    bad.mkdir(parents=True)
    (bad / "checkpoint.msgpack").write_bytes(b"\x00 not a checkpoint")  # its resume fails
    done = _study(*args)
    assert done.returncode == 1
    assert "FAILED dqn/curved_road/seed1" in done.stdout and "checkpoint" in done.stdout
    runs = {r["seed"]: r for r in _index(out)["runs"]}
    assert runs[0]["status"] == "done" and runs[1]["status"] == "failed"
    assert runs[1]["returncode"] == 2 and "checkpoint" in runs[1]["log_tail"]


def _shipped_run(dest, settings, eval_steps=200, steps=2000):
    folder = dest / "curved_road" / "qr-dqn" / "seed1"
    folder.mkdir(parents=True)
    config = {"agent": "qr-dqn", "scenario": "curved_road", "steps": steps, "seeds": 1, "seed": 1, "chunk": 250,
              "checkpoint_every": 500, "settings": settings}
    (folder / "run.json").write_text(json.dumps({"config": config, "command": "python -m jaxocc.train ..."}))
    (folder / "eval.json").write_text(json.dumps({"steps_per_seed": eval_steps, "summary": {}}))
    (folder / study.POLICY).write_bytes(b"policy bytes")
    (folder / "train.log").write_text("log\n")
    return folder


def test_a_shipped_run_of_the_same_grid_is_taken_back_and_no_other(tmp_path):
    grid = {"agents": ["qr-dqn"], "scenes": ["curved_road"], "seeds": [0, 1], "steps": 2000,
            "settings": {"num_envs": 2}, "eval_steps": 200, "checkpoint_every": 500}
    cases = {"same": ({"num_envs": 2}, 200, 2000, True), "other settings": ({"num_envs": 4}, 200, 2000, False),
             "other eval steps": ({"num_envs": 2}, 100, 2000, False), "other steps": ({"num_envs": 2}, 200, 4000, False)}
    for name, (settings, eval_steps, steps, taken) in cases.items():
        dest = tmp_path / name / "ship"
        _shipped_run(dest, settings, eval_steps, steps)
        task = study.Task("qr-dqn", "curved_road", 1, tmp_path / name / "out")
        task.folder.mkdir(parents=True)
        assert study.adopt_shipped(task, grid, dest) is taken, name
        assert (study.next_command(task, grid) is None) is taken, name
        if taken:
            assert (task.folder / study.POLICY).read_bytes() == b"policy bytes"
            assert (task.folder / "train.log").read_text() == "log\n"
    other_seed = study.Task("qr-dqn", "curved_road", 0, tmp_path / "seed0")
    assert not study.adopt_shipped(other_seed, grid, tmp_path / "same" / "ship")  # nothing shipped for seed 0
    broken = tmp_path / "broken" / "ship"
    (_shipped_run(broken, {"num_envs": 2}) / "run.json").write_text("{not json")
    assert not study.adopt_shipped(study.Task("qr-dqn", "curved_road", 1, tmp_path / "b"), grid, broken)


def test_bad_input_exits_2_before_anything_trains(tmp_path, capsys):
    out = tmp_path / "s"
    for args, message in ((["--agents", "ppo"], "valid agents: sac"),
                          (["--scenes", "roundabout"], "valid scenes: "),
                          (["--seeds", "0"], "--seeds must be > 0"),
                          (["--set", "nonsense=1"], "expected KEY=VALUE")):
        # in-process; the last case below goes through `python -m`
        err = refused(study.main, [*args, "--out", str(out), "--no-progress"], capsys)
        assert message in err, err
    assert not out.exists() or not any(out.rglob("metrics.jsonl"))
    out.mkdir(parents=True, exist_ok=True)
    (out / "study.json").write_text(json.dumps({"grid": {"agents": ["dqn"], "scenes": ["curved_road"], "seeds": [0],
                                                          "steps": 500000, "settings": {}, "eval_steps": 10000,
                                                          "checkpoint_every": 50000}, "runs": []}))
    done = _study("--agents", "qr-dqn", "--out", str(out), "--no-progress")
    assert done.returncode == 2 and "different grid" in done.stderr and "agents: folder ['dqn']" in done.stderr


def test_snapshots_pass_to_every_run_and_are_part_of_the_grid(tmp_path, capsys):
    base = ["--agents", "qr-dqn", "--scenes", "curved_road", "--seeds", "1"]
    plain = study.grid_of(study.make_parser().parse_args(base + ["--out", str(tmp_path / "a")]))
    assert "snapshots" not in plain  # a study index written before the option still matches
    snap = study.grid_of(study.make_parser().parse_args(base + ["--snapshots", "--out", str(tmp_path / "a")]))
    assert snap == dict(plain, snapshots=True)
    task = study.Task("qr-dqn", "curved_road", 0, tmp_path / "a" / "curved_road" / "qr-dqn" / "seed0")
    assert "--snapshots" in study.train_command(task, snap) and "--snapshots" not in study.train_command(task, plain)
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "study.json").write_text(json.dumps({"grid": snap, "runs": []}))
    err = refused(study.main, base + ["--out", str(tmp_path / "a"), "--no-progress"], capsys)
    assert "different grid (snapshots: folder True, now None)" in err


@pytest.mark.slow
def test_an_unreachable_ray_cluster_exits_2(tmp_path):
    start = time.time()
    done = _study("--ray", "127.0.0.1:1", "--agents", "qr-dqn", "--out", str(tmp_path / "s"), "--no-progress",
                  timeout=300)
    assert done.returncode == 2 and "cannot reach the Ray cluster at '127.0.0.1:1'" in done.stderr, done.stderr
    assert time.time() - start < 60  # refused up front, not after ray's own retries
    done = _study("--ray", "not-an-address", "--agents", "qr-dqn", "--out", str(tmp_path / "s"), "--no-progress")
    assert done.returncode == 2 and "cannot reach the Ray cluster at 'not-an-address'" in done.stderr


@pytest.mark.slow
def test_the_grid_runs_as_ray_tasks_and_a_killed_run_resumes(tmp_path):
    ray = pytest.importorskip("ray")
    out = tmp_path / "s"
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        args = ["--agents", "dqn", "--seeds", "2", "--ray", "auto", "--out", str(out), *TINY]
        # Kill seed 0's training process mid-way: the study reports it failed, the other finishes.
        folder = out / "curved_road" / "dqn" / "seed0"
        killer = subprocess.Popen([sys.executable, "-c", (
            "import pathlib, subprocess, time\n"
            f"p = pathlib.Path({str(folder / 'checkpoint.msgpack')!r})\n"
            "end = time.time() + 600\n"
            "while not p.exists() and time.time() < end: time.sleep(0.2)\n"
            f"subprocess.run(['pkill', '-f', 'jaxocc.train --agent dqn --scenario curved_road --seed 0 '])\n")])
        assert study.main(args) == 1
        killer.wait(timeout=60)
        runs = {r["seed"]: r for r in _index(out)["runs"]}
        assert runs[0]["status"] == "failed" and runs[1]["status"] == "done"
        assert study.main(args) == 0  # rerun: seed 0 resumes from its checkpoint
        runs = {r["seed"]: r for r in _index(out)["runs"]}
        assert runs[0]["status"] == "done" and runs[0]["env_steps"] == 2000
        assert "--resume" in (folder / "train.log").read_text()
    finally:
        ray.shutdown()
