"""The Table 1 and figures scripts, on real evaluations and real run logs."""
import json
import pathlib
import shutil

import pytest

from benchmarks import figures, table1
from jaxocc.evaluation import table

SHIPPED = pathlib.Path(__file__).resolve().parents[1] / "checkpoints/pedestrian_crossing/dqn/policy-seed0.msgpack"


def test_markdown_marks_missing_agents_and_shows_the_paper_beside():
    results = {"curved_road": {"aware": {"r_bar": 100.0, "collision_pct": 0.0, "v_bar": 7.0, "a5": -3.0}},
               "pedestrian_crossing": {}}
    md = table.markdown(results).splitlines()
    assert md[0].startswith("| agent | r_bar curved_road | coll % curved_road")
    aware = next(line for line in md if line.startswith("| aware "))
    assert "100.00 (134.79)" in aware and "0.00 (0)" in aware and "missing (100.51)" in aware
    sac = next(line for line in md if line.startswith("| sac "))
    assert sac.count("missing") == 8  # no checkpoint: never filled in
    tau = next(line for line in md if line.startswith("| cqr-dqn-tau "))
    assert "missing (-)" in tau  # the paper gives no crossing collision rate for CQR-DQN_tau


@pytest.mark.slow
def test_table1_evaluates_planners_and_writes_json(tmp_path, capsys):
    table1.main(["--steps", "128", "--checkpoints", str(tmp_path / "none"), "--out", str(tmp_path)])
    data = json.loads((tmp_path / "table1_jax.json").read_text())
    for scene in table.SCENES:
        assert set(data["results"][scene]) == set(table.PLANNERS)
        assert data["results"][scene]["fixed"]["steps"] == 128
    out = capsys.readouterr().out
    assert "missing" in out and "| fixed |" in out


@pytest.mark.slow
def test_figures_from_run_logs_and_rollouts(tmp_path):
    run = tmp_path / "ckpt" / "pedestrian_crossing" / "qr-dqn"
    run.mkdir(parents=True)
    lines = [{"env_steps": 4000 * (i + 1), "seed": s, "mean_return": float(i + s), "collision_rate": 0.5,
              "mean_speed": 5.0, "difficulty": 1} for s in (0, 1) for i in range(8)]
    (run / "metrics.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    assert figures.read_runs(tmp_path / "ckpt", "pedestrian_crossing") == {}  # not finished yet
    shutil.copy(SHIPPED, run / "policy-seed0.msgpack")  # a real policy file: the run is finished
    runs = figures.read_runs(tmp_path / "ckpt", "pedestrian_crossing")
    assert set(runs) == {"qr-dqn"} and set(runs["qr-dqn"]) == {0, 1}
    assert figures.plot_training_curves(tmp_path / "ckpt", tmp_path / "curves.png") == 1
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    names = figures.plot_behaviour(tmp_path / "ckpt", tmp_path / "behaviour.png", steps=128)
    assert names == ["fixed", "naive", "aware", "qr-dqn"]
    assert (tmp_path / "behaviour.png").stat().st_size > 10_000
