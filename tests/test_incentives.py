"""benchmarks.incentives: the scene rules' incentives hold at the shipped layout, and a setting
that breaks them is reported (not hidden), with the failing states named."""
import json
import subprocess
import sys
import pathlib

import pytest

from benchmarks import incentives

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_the_incentives_hold_at_the_default_layout(tmp_path):
    out = tmp_path / "incentives.json"
    result = incentives.main(["--out", str(out)])
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    assert all(c["passed"] for c in result["checks"]), result["checks"]
    by_scene = {s: [r for r in result["threats"] if r["scene"] == s] for s in ("pedestrian_crossing", "curved_road")}
    for rows in by_scene.values():
        assert any(r["keep"]["collided"] and not r["brake"]["collided"] for r in rows)  # stoppable threats
        assert any(r["brake"]["collided"] for r in rows)  # and a hidden hazard


@pytest.mark.slow
def test_a_short_sighted_gamma_fails_the_check_and_says_where(tmp_path):
    done = subprocess.run([sys.executable, "-m", "benchmarks.incentives", "--gamma", "0.5", "--out",
                           str(tmp_path / "i.json")], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert done.returncode == 1
    assert "FAIL stopping is worth more than crashing wherever it is possible: " in done.stdout
    assert "(discounted)" in done.stdout
    checks = json.loads((tmp_path / "i.json").read_text())["checks"]
    assert not checks[0]["passed"] and checks[0]["failing"]


def test_bad_arguments_exit_2(capsys):
    with pytest.raises(SystemExit) as info:
        incentives.main(["--gamma", "1.5"])
    assert info.value.code == 2 and "--gamma must be in (0, 1)" in capsys.readouterr().err
