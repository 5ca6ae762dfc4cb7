"""The demo main job and the throughput benchmark run for real, on small settings."""
import json
import subprocess
import sys

import matplotlib.image
import pytest


@pytest.mark.slow
def test_demo_renders_both_scenes_and_rolls_out(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "jaxocc", "--out", str(tmp_path), "--envs", "8", "--steps", "40",
         "--eval-steps", "64"],
        capture_output=True, text=True, timeout=600,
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
        assert {"fixed", "naive", "aware"} <= set(table[scene])
    assert "| aware |" in done.stdout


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
