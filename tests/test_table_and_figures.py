"""The Table 1 and figures scripts, on real evaluations and real run logs."""
import json
import pathlib
import shutil

import pytest

from benchmarks import figures, table1
from jaxocc.evaluation import table

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "checkpoints/pedestrian_crossing/dqn/seed0/policy-seed0.msgpack"
SEED1_DQN = ROOT / "checkpoints/pedestrian_crossing/dqn/seed1/policy-seed0.msgpack"  # the shipped seed 1


def test_markdown_marks_missing_agents_and_shows_intervals_and_the_paper_beside():
    aware = {"r_bar": 100.0, "r_bar_ci95": 5.0, "collision_pct": 0.0, "collision_pct_ci95": (0.0, 1.5),
             "v_bar": 7.0, "a5": -3.0}
    qr = {"r_bar": 90.0, "r_bar_seeds_ci95": (80.0, 95.5), "collision_pct": 10.0,
          "collision_pct_seeds_ci95": (5.0, 15.0), "v_bar": 8.0, "v_bar_seeds_ci95": (7.0, 9.0),
          "a5": -2.0, "a5_seeds_ci95": (float("nan"), float("nan"))}
    results = {"curved_road": {"aware": {"seeds": [], "per_seed": {}, "summary": aware},
                               "qr-dqn": {"seeds": [0, 1, 2], "per_seed": {}, "summary": qr}},
               "pedestrian_crossing": {}}
    md = table.markdown(results)
    curve, crossing = md.split("pedestrian_crossing:")
    assert "| agent | seeds | r_bar | coll % | v_bar | a 5th pct |" in curve
    line = next(x for x in curve.splitlines() if x.startswith("| aware "))
    assert line == "| aware | - | 100.00 [95.00, 105.00] (134.79) | 0.00 [0.00, 1.50] (0) | 7.00 (7.26) | -3.00 (-3.07) |"
    line = next(x for x in curve.splitlines() if x.startswith("| qr-dqn "))
    assert line.startswith("| qr-dqn | 0,1,2 | 90.00 [80.00, 95.50] (128.53) | 10.00 [5.00, 15.00] (20.26) |")
    assert line.endswith("| -2.00 (-4) |")  # no interval where there is none
    sac = next(x for x in curve.splitlines() if x.startswith("| sac "))
    assert sac.count("missing") == 4  # no policy file: never filled in
    tau = next(x for x in crossing.splitlines() if x.startswith("| cqr-dqn-tau "))
    assert "missing (-)" in tau  # the paper gives no crossing collision rate for CQR-DQN_tau


def test_seeds_are_found_in_the_seed_folders_and_parsed(tmp_path):
    for k in (2, 0, 10):
        (tmp_path / "curved_road" / "dqn" / f"seed{k}").mkdir(parents=True)
        shutil.copy(SHIPPED, table.policy_path(tmp_path, "curved_road", "dqn", k))
    (tmp_path / "curved_road" / "dqn" / "seed5").mkdir()  # a run not finished: no policy file
    assert table.shipped_seeds(tmp_path, "curved_road", "dqn") == [0, 2, 10]
    assert table.shipped_seeds(tmp_path, "curved_road", "sac") == []
    assert table.chosen_seeds(tmp_path, "curved_road", "dqn", "all") == [0, 2, 10]
    assert table.chosen_seeds(tmp_path, "curved_road", "dqn", (2, 5)) == [2]
    assert table.parse_seeds(["all"]) == "all" and table.parse_seeds(["3", "0", "3"]) == (0, 3)
    (tmp_path / "curved_road" / "dqn" / "seed01").mkdir()  # not a seed folder's name
    shutil.copy(SHIPPED, tmp_path / "curved_road" / "dqn" / "seed01" / table.POLICY_FILE)
    assert table.shipped_seeds(tmp_path, "curved_road", "dqn") == [0, 2, 10]
    for bad in (["first"], ["-1"], []):
        with pytest.raises(ValueError, match="--seeds takes 'all' or training seeds"):
            table.parse_seeds(bad)


@pytest.mark.slow
def test_table1_evaluates_planners_and_seeds_writes_json_and_resumes(tmp_path, capsys):
    ck = tmp_path / "ck"
    for k, source in ((0, SHIPPED), (1, SEED1_DQN)):  # two real dqn policy files as two seeds
        table.policy_path(ck, "pedestrian_crossing", "dqn", k).parent.mkdir(parents=True)
        shutil.copy(source, table.policy_path(ck, "pedestrian_crossing", "dqn", k))
    table1.main(["--steps", "128", "--checkpoints", str(ck), "--out", str(tmp_path)])
    data = json.loads((tmp_path / "table1_jax.json").read_text())
    assert set(data["results"]["curved_road"]) == set(table.PLANNERS)
    assert set(data["results"]["pedestrian_crossing"]) == set(table.PLANNERS) | {"dqn"}
    assert data["results"]["curved_road"]["fixed"]["summary"]["steps"] == 128
    row = data["results"]["pedestrian_crossing"]["dqn"]
    assert row["seeds"] == [0, 1] and set(row["per_seed"]) == {"0", "1"}
    values = [row["per_seed"][k]["v_bar"] for k in ("0", "1")]
    assert values[0] != values[1]  # two policies
    assert row["summary"]["v_bar"] == pytest.approx(sum(values) / 2)
    assert row["summary"]["v_bar_seeds_ci95"] == pytest.approx((min(values), max(values)))
    out = capsys.readouterr().out
    assert "missing" in out and "| fixed | - |" in out and "| dqn | 0,1 |" in out
    # a rerun reuses every evaluation of the same files; a changed file is evaluated again
    shutil.copy(SHIPPED, table.policy_path(ck, "pedestrian_crossing", "dqn", 1))
    calls = []
    real = table.evaluate.evaluate
    table.evaluate.evaluate = lambda *a, **k: calls.append(a) or real(*a, **k)
    try:
        again = table1.main(["--steps", "128", "--checkpoints", str(ck), "--out", str(tmp_path), "--seeds", "0", "1"])
    finally:
        table.evaluate.evaluate = real
    assert [c[0] for c in calls] == [str(table.policy_path(ck, "pedestrian_crossing", "dqn", 1))]
    assert again["pedestrian_crossing"]["dqn"]["per_seed"]["1"]["v_bar"] == pytest.approx(values[0])


@pytest.mark.slow
def test_figures_from_run_logs_and_rollouts(tmp_path):
    for s in (0, 1):
        run = tmp_path / "ckpt" / "pedestrian_crossing" / "qr-dqn" / f"seed{s}"
        run.mkdir(parents=True)
        lines = [{"env_steps": 4000 * (i + 1), "seed": s, "mean_return": float(i + s), "collision_rate": 0.5,
                  "mean_speed": 5.0, "difficulty": 1} for i in range(8)]
        (run / "metrics.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    assert figures.read_runs(tmp_path / "ckpt", "pedestrian_crossing") == {}  # not finished yet
    for s in (0, 1):  # a real policy file: the run is finished
        shutil.copy(SHIPPED, tmp_path / "ckpt" / "pedestrian_crossing" / "qr-dqn" / f"seed{s}" / "policy-seed0.msgpack")
    runs = figures.read_runs(tmp_path / "ckpt", "pedestrian_crossing")
    assert set(runs) == {"qr-dqn"} and set(runs["qr-dqn"]) == {0, 1}
    assert runs["qr-dqn"][1][1]["mean_return"][0] == 1.0  # seed 1's own log
    assert figures.plot_training_curves(tmp_path / "ckpt", tmp_path / "curves.png") == 2
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    names = figures.plot_behaviour(tmp_path / "ckpt", tmp_path / "behaviour.png", steps=128)
    assert names == ["fixed", "naive", "aware", "qr-dqn"]
    assert (tmp_path / "behaviour.png").stat().st_size > 10_000
