"""benchmarks.update_ratio: greedy curves of snapshot runs, resumable, with its bad input refused."""
import json
import shutil

import pytest

from conftest import refused
from benchmarks import update_ratio
from jaxocc import training
from jaxocc.training.cli import main as train_main
from jaxocc.training.config import config_of_record, loop_dict

SMALL = ["--set", "buffer_size=400", "--set", "features=32", "--set", "learning_starts=40",
         "--set", "n_quantiles=4", "--set", "num_envs=4"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two tiny QR-DQN runs on the curve at 1 and 2 updates per vector step of 4 envs (seeds 1 and 3), with snapshots."""
    root = tmp_path_factory.mktemp("ratio")
    for u in (1, 2):  # the second with seed 3: its metrics name seed index 0
        train_main(["--agent", "qr-dqn", "--scenario", "curved_road", "--steps", "80", "--chunk", "10", "--seed", str(2 * u - 1),
                    "--checkpoint-every", "40", "--snapshots", "--no-progress", "--out", str(root / f"u{u}"),
                    "--set", f"updates_per_step={u}", *SMALL])
    return root


@pytest.mark.slow
def test_curves_hold_one_point_per_snapshot_with_its_ratio_and_compute_and_resume(runs, tmp_path, capsys):
    out = tmp_path / "out"
    assert update_ratio.main([str(runs), "--eval-steps", "80", "--out", str(out)]) == 0
    points = json.loads((out / "curves.json").read_text())["points"]
    # the final policy is the snapshot at 80 env steps: one point
    assert sorted((p["ratio"], p["env_steps"]) for p in points) == [(0.25, 40), (0.25, 80), (0.5, 40), (0.5, 80)]
    # a run without snapshots gives its final policy's point
    plain = tmp_path / "plain"
    shutil.copytree(runs / "u1", plain, ignore=shutil.ignore_patterns("snapshots", "checkpoint.msgpack"))
    assert update_ratio.points_of(plain) == [(0, 80, plain / "policy-seed0.msgpack")]
    for p in points:  # learning starts at env step 40: no update before it, then u per vector step of 4 envs
        assert p["updates"] == (p["env_steps"] - 40) // 4 * p["updates_per_step"]
        assert 0 <= p["collision_pct"] <= 100 and p["train_seconds"] > 0 and p["scene"] == "curved_road"
        assert p["seed"] == (1 if p["updates_per_step"] == 1 else 3)
    assert (out / "update_ratio.png").stat().st_size > 10_000
    capsys.readouterr()
    assert update_ratio.main([str(runs), "--eval-steps", "80", "--out", str(out)]) == 0  # nothing evaluated again
    assert "collisions" not in capsys.readouterr().out
    assert json.loads((out / "curves.json").read_text())["points"] == points


@pytest.mark.slow
def test_add_keeps_the_points_of_runs_not_named(runs, tmp_path):
    """--add keeps OUT's points of other runs (trained elsewhere: their folders gone) and lists both calls."""
    out = tmp_path / "out"
    elsewhere = tmp_path / "elsewhere"
    shutil.copytree(runs / "u1", elsewhere)
    assert update_ratio.main([str(elsewhere), "--eval-steps", "80", "--out", str(out)]) == 0
    first = json.loads((out / "curves.json").read_text())["points"]
    shutil.rmtree(elsewhere)  # the machine that trained it is gone; its points stay only in curves.json
    assert update_ratio.main([str(runs / "u2"), "--eval-steps", "80", "--out", str(out), "--add"]) == 0
    curves = json.loads((out / "curves.json").read_text())
    assert curves["points"][:2] == first and [p["updates_per_step"] for p in curves["points"]] == [1, 1, 2, 2]
    assert len(curves["commands"]) == 2 and str(elsewhere) in curves["commands"][0]
    assert update_ratio.main([str(runs / "u2"), "--eval-steps", "80", "--out", str(out)]) == 0  # without: these runs only
    assert [p["updates_per_step"] for p in json.loads((out / "curves.json").read_text())["points"]] == [2, 2]


def test_update_counts_start_at_learning_starts():
    facts = {"learning_starts": 2000, "num_envs": 16, "updates_per_step": 4}
    assert update_ratio.updates_at(facts, 1000) == 0
    assert update_ratio.updates_at(facts, 500_000) == (500_000 - 2000) // 16 * 4


def test_bad_input_is_refused(tmp_path, capsys):
    assert "is not a folder" in refused(update_ratio.main, [str(tmp_path / "nowhere")], capsys)
    (tmp_path / "empty").mkdir()
    assert "no trained run" in refused(update_ratio.main, [str(tmp_path / "empty")], capsys)
    runs = tmp_path / "run"  # a run's record with no snapshot yet: enough for the checks made up front
    (runs / "snapshots").mkdir(parents=True)
    (runs / "snapshots" / "policy-seed0-40.msgpack").write_bytes(b"")  # found, not read before the checks
    (runs / "run.json").write_text(json.dumps({"config": training.RunConfig(agent="qr-dqn", scenario="curved_road").to_json()}))
    assert "shorter than one episode" in refused(update_ratio.main, [str(runs), "--eval-steps", "10",
                                                                    "--out", str(tmp_path / "o")], capsys)
    bad = tmp_path / "bad"
    (bad / "snapshots").mkdir(parents=True)
    (bad / "snapshots" / "policy-seed0-40.msgpack").write_bytes(b"")
    (bad / "run.json").write_text(json.dumps({"config": {"agent": "nobody"}}))
    assert "not a training run's record" in refused(update_ratio.main, [str(bad)], capsys)
    (tmp_path / "o2").mkdir()
    (tmp_path / "o2" / "curves.json").write_text("[1, 2]")
    assert "not an update_ratio results file" in refused(update_ratio.main, [str(runs), "--eval-steps", "80",
                                                                              "--out", str(tmp_path / "o2")], capsys)


def test_run_config_round_trips_through_json():
    cfg = training.RunConfig(agent="qr-sac", scenario="curved_road", settings=(("updates_per_step", 4),)).validate()
    assert training.RunConfig.from_json(json.loads(json.dumps(cfg.to_json()))) == cfg
    with pytest.raises(ValueError, match="unknown fields"):
        training.RunConfig.from_json({"agent": "sac", "colour": 3})


def test_a_run_s_other_settings_make_its_own_curve(tmp_path):
    """run_facts names a run's settings other than the ratio (its variant); the curve's label says it."""
    for name, settings in (("plain", (("updates_per_step", 4),)), ("box", (("updates_per_step", 4), ("v_f_max", 17.0)))):
        (tmp_path / name).mkdir()
        cfg = training.RunConfig(agent="qr-sac", scenario="curved_road", settings=settings)
        (tmp_path / name / "run.json").write_text(json.dumps({"config": cfg.to_json()}))
    plain, box = update_ratio.run_facts(tmp_path / "plain"), update_ratio.run_facts(tmp_path / "box")
    assert plain["variant"] == "" and box["variant"] == "v_f_max=17.0"
    assert plain["ratio"] == box["ratio"] == 0.25
    assert update_ratio.curve_name(box) == " (v_f_max=17.0)" and update_ratio.curve_name(plain) == ""


def test_a_run_recorded_before_0_5_counts_the_updates_it_made(tmp_path):
    """A run.json without a loop record trained at that time's default, 1 update per vector step,
    whatever today's default (4); one with the record at what it names. Its variant stays ''."""
    run = tmp_path / "run"
    (run / "snapshots").mkdir(parents=True)
    cfg = training.RunConfig(agent="qr-dqn", scenario="curved_road")
    (run / "run.json").write_text(json.dumps({"config": cfg.to_json()}))
    facts = update_ratio.run_facts(run)
    assert (facts["updates_per_step"], facts["ratio"], facts["variant"]) == (1, 1 / 16, "")
    assert cfg.loop_config().updates_per_step == 4  # today's default for the same record
    (run / "run.json").write_text(json.dumps({"config": cfg.to_json(), "loop": loop_dict(cfg.loop_config())}))
    assert update_ratio.run_facts(run)["updates_per_step"] == 4
    assert config_of_record(cfg.to_json()).settings == (("updates_per_step", 1),)
    with pytest.raises(ValueError, match="must name every LoopConfig field"):
        config_of_record(cfg.to_json(), {"updates_per_step": 4})
