"""The demo main job and the throughput benchmark run for real, on small settings."""
import json
import pathlib
import shutil
import subprocess
import sys

import matplotlib.image
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_demo_renders_both_scenes_and_rolls_out(tmp_path):
    """The demo, its table from a checkpoints folder of two real agents' seed 0 (one per family:
    the shipped qr-dqn and cqr-sac-pi; the SUMO main job's test loads every
    shipped one), the others marked missing."""
    ck = tmp_path / "checkpoints"
    for scene in ("pedestrian_crossing", "curved_road"):
        for agent, source in (("qr-dqn", ROOT / "checkpoints" / scene / "qr-dqn" / "seed0"),
                              ("cqr-sac-pi", ROOT / "checkpoints" / scene / "cqr-sac-pi" / "seed0")):
            (ck / scene / agent / "seed0").mkdir(parents=True)
            shutil.copy(source / "policy-seed0.msgpack", ck / scene / agent / "seed0")
    done = subprocess.run(
        [sys.executable, "-m", "jaxocc", "--out", str(tmp_path), "--envs", "8", "--steps", "40",
         "--eval-steps", "64", "--checkpoints", str(ck)],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    results = json.loads((tmp_path / "rollout.json").read_text())
    assert set(results) == {"pedestrian_crossing", "curved_road"}
    for scene, stats in results.items():
        assert stats["episodes"] >= 8  # 40 steps > the 30-step time limit
        assert 0.0 <= stats["collision_rate"] <= 1.0
        assert stats["env_steps_per_s"] > 0
        assert matplotlib.image.imread(tmp_path / f"{scene}.png").shape[1] > 600
        assert scene in done.stdout
    table = json.loads((tmp_path / "table1_jax.json").read_text())["results"]
    for scene in ("pedestrian_crossing", "curved_road"):
        assert set(table[scene]) == {"fixed", "naive", "aware", "qr-dqn", "cqr-sac-pi"}
    assert "| aware | - |" in done.stdout and "| sac | - | missing" in done.stdout


def test_demo_rejects_bad_arguments(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "jaxocc", "--out", str(tmp_path), "--difficulty", "9"],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 2 and "difficulty must be an int in 1..5" in done.stderr


@pytest.mark.slow
def test_throughput_benchmark_writes_json(tmp_path):
    out = tmp_path / "throughput.json"
    cmd = [sys.executable, "-m", "benchmarks.throughput", "--scenes", "curved_road", "--batch-sizes", "2",
           "--devices", "1", "2", "--steps", "2", "--repeats", "1", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    report = json.loads(out.read_text())
    for devices in ("1", "2"):
        assert report["env_steps_per_s"][devices]["curved_road"]["2"] > 0
    assert report["reference_scan_720_beams_per_s"]["curved_road"] > 0
    assert "best:" in done.stdout


@pytest.mark.slow
def test_main_job_eval_sumo_covers_every_planner_and_shipped_agent(tmp_path):
    """The README's first command, on 2 episodes: every planner and every shipped policy, both scenes."""

    done = subprocess.run([sys.executable, "-m", "benchmarks.eval_sumo", "--episodes", "2", "--out", str(tmp_path),
                           "--no-progress"], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    table = json.loads((tmp_path / "table1_sumo.json").read_text())["table"]
    for scene in ("pedestrian_crossing", "curved_road"):
        shipped = {p.parent.parent.name for p in pathlib.Path("checkpoints", scene).glob("*/seed0/policy-seed0.msgpack")}
        assert set(table[scene]) == {"fixed", "naive", "aware"} | shipped
        for name, row in table[scene].items():
            assert row["seeds"] == ([] if name in ("fixed", "naive", "aware") else [0])
            assert [p["episodes"] for p in row["per_seed"]] == [2]
    assert len((tmp_path / "episodes.jsonl").read_text().splitlines()) == sum(len(t) * 2 for t in table.values())


@pytest.mark.slow
def test_throughput_benchmark_adds_the_sumo_figures(tmp_path):
    out = tmp_path / "throughput.json"
    cmd = [sys.executable, "-m", "benchmarks.throughput", "--scenes", "curved_road", "--batch-sizes", "64",
           "--devices", "1", "--steps", "2", "--repeats", "1", "--sumo", "--sumo-steps", "40", "--workers", "2",
           "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    report = json.loads(out.read_text())
    row = report["sumo"]["curved_road"]
    assert row["sumo_env_1_process"] > 0 and row["sumo_env_2_processes"] > 0 and row["raw_libsumo_transitions"] > 0
    ratios = report["ratios"]["curved_road"]
    assert ratios["jax_over_sumo_env_1_process"] == pytest.approx(
        report["best_env_steps_per_s"]["curved_road"] / row["sumo_env_1_process"])
    assert "JAX/SumoEnv" in done.stdout
