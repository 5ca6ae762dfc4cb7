"""benchmarks.budget: the learning-curve check on real training logs, and hand-made ones."""
import json
import subprocess
import sys

import pytest

from benchmarks import budget

REAL = "checkpoints/pedestrian_crossing/qr-dqn/seed0"  # a shipped 500k-env-step run


def _rows(values, episodes=100):
    return [{"env_steps": 4000 * (i + 1), "episodes": episodes, "mean_return": v, "collision_rate": 0.1,
             "mean_speed": 8.0} for i, v in enumerate(values)]


def test_a_rising_curve_is_not_flat_and_a_level_one_is():
    rising = budget.check(_rows([float(i) for i in range(50)]), last=100_000, window=25_000)
    assert not rising["flat"]
    slope = rising["slopes_per_100k"]["mean_return"]
    assert slope["slope"] == pytest.approx(25.0)  # 1 per 4k env steps = 25 per 100k
    assert slope["ci95"][0] == pytest.approx(25.0) == pytest.approx(slope["ci95"][1])  # exactly linear
    level = budget.check(_rows([10.0 + (-1) ** i for i in range(50)]), last=100_000, window=25_000)
    assert level["flat"] and len(level["windows"]) == 4
    assert [w["from"] for w in level["windows"]] == [100_000, 125_000, 150_000, 175_000]


def test_chunks_without_an_episode_are_left_out():
    rows = _rows([5.0] * 50)
    rows[-3].update(episodes=0, mean_return=None, collision_rate=None)
    out = budget.check(rows, last=100_000, window=25_000)
    assert sum(w["episodes"] for w in out["windows"]) == 24 * 100


def test_the_cli_on_a_shipped_run_writes_json_and_refuses_bad_input(tmp_path):
    out = tmp_path / "b.json"
    report = budget.main([REAL, "--out", str(out)])
    saved = json.loads(out.read_text())
    assert saved["runs"][REAL]["env_steps"] == 500_000 == report["runs"][REAL]["env_steps"]
    assert len(saved["runs"][REAL]["windows"]) == 4
    done = subprocess.run([sys.executable, "-m", "benchmarks.budget", str(tmp_path), "--out", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "has no metrics.jsonl" in done.stderr
