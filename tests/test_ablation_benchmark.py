"""`python -m benchmarks.ablations`: its differentiable parts (and their resume), and the risk-level
ablation (run layout, Pareto front, training a level, the study's part)."""
import json
import pathlib
import shutil

import jax
import numpy as np
import pytest

import jaxocc
from benchmarks import ablations
from jaxocc import agents
from jaxocc.agents import dqn, policies
from jaxocc.evaluation import risk_levels

ROOT = pathlib.Path(__file__).resolve().parents[1]
SMALL = (("buffer_size", 400), ("features", 32), ("learning_starts", 40), ("n_quantiles", 8), ("num_envs", 4))


def test_pareto_front_by_hand():
    # (speed, collision %): B is slower and riskier than A; C is the fastest; D the safest;
    # E ties A's speed with more collisions; F equals A exactly (neither dominates the other)
    pts = [(8.0, 20.0), (6.0, 30.0), (10.0, 40.0), (2.0, 0.0), (8.0, 25.0), (8.0, 20.0)]
    assert risk_levels.pareto_front(pts) == [True, False, True, True, False, True]
    assert risk_levels.pareto_front([]) == []


def test_levels_map_to_runs_and_commands():
    ck = pathlib.Path("checkpoints")
    assert risk_levels.run_dir(ck, "curved_road", "mean") == ck / "curved_road" / "qr-dqn" / "seed0"
    assert risk_levels.run_dir(ck, "curved_road", "q1") == ck / "curved_road" / "cqr-dqn-pi" / "seed0"
    assert risk_levels.run_dir(ck, "curved_road", "cvar:0.25") == ck / "risk" / "curved_road" / "cvar0.25"
    assert risk_levels.train_command(ck, "pedestrian_crossing", "cvar:0.1") == (
        "python -m jaxocc.train --agent cqr-dqn-pi --scenario pedestrian_crossing --steps 500000 "
        "--set updates_per_step=2 --set value=cvar:0.1 --out checkpoints/risk/pedestrian_crossing/cvar0.1 --no-progress")
    assert risk_levels.train_command(ck, "curved_road", "mean") == (  # the study's budget, as it ships
        "python -m jaxocc.train --agent qr-dqn --scenario curved_road --steps 500000 "
        "--set updates_per_step=2 --out checkpoints/curved_road/qr-dqn/seed0 --no-progress")
    # the shipped endpoints are exactly these levels' configs
    for level, shipped in risk_levels.SHIPPED.items():
        assert agents.config("cqr-dqn-pi", value=level) == agents.config(shipped)
    with pytest.raises(ValueError, match="cvar level must be in"):
        risk_levels.check_level("cvar:0")
    with pytest.raises(ValueError, match="unknown value 'safe'"):
        risk_levels.run_config("curved_road", "safe")


@pytest.mark.slow
def test_train_level_exports_a_policy_that_values_by_its_level(tmp_path):
    policy_file = risk_levels.train_level(tmp_path, "pedestrian_crossing", "cvar:0.5", steps=160, settings=SMALL,
                                          progress=False)
    assert policy_file == tmp_path / "risk" / "pedestrian_crossing" / "cvar0.5" / "policy-seed0.msgpack"
    run = json.loads((policy_file.parent / "run.json").read_text())
    assert run["config"]["settings"]["value"] == "cvar:0.5" and "--set value=cvar:0.5" in run["command"]
    policy = policies.load(policy_file)
    assert policy.agent == "cqr-dqn-pi" and policy.config.value == "cvar:0.5"
    # it acts greedily under CVaR_0.5 of its quantiles, not under the agent's default q_1
    obs = jax.random.uniform(jax.random.PRNGKey(1), (256,) + policy.obs_shape)
    table = np.asarray(agents.driving_actions(jaxocc.make("pedestrian_crossing").make_params()))
    by_level = {v: dqn.DQN(policy.config.replace(value=v), len(table), table).act(policy.params, obs)
                for v in ("cvar:0.5", "q1")}
    np.testing.assert_array_equal(np.asarray(policy.act(obs)), np.asarray(by_level["cvar:0.5"]))
    assert np.any(np.asarray(by_level["q1"]) != np.asarray(by_level["cvar:0.5"]))
    # a second call finds the policy and trains nothing
    mtime = policy_file.stat().st_mtime_ns
    assert risk_levels.train_level(tmp_path, "pedestrian_crossing", "cvar:0.5", steps=160, settings=SMALL,
                                   progress=False) == policy_file
    assert policy_file.stat().st_mtime_ns == mtime


@pytest.mark.slow
def test_risk_part_evaluates_levels_and_planners_and_plots(tmp_path, capsys):
    """The risk part on real runs (two levels, 2,048 steps: 32 vector steps of 64 envs, so episodes
    end): the shipped qr-dqn seed 0 on the curve, and the shipped CVaR_0.5 run there."""
    ck = tmp_path / "checkpoints"
    for level, source in (("mean", ROOT / "checkpoints/curved_road/qr-dqn/seed0"),
                          ("cvar:0.5", ROOT / "checkpoints/risk/curved_road/cvar0.5")):
        folder = risk_levels.run_dir(ck, "curved_road", level)
        folder.mkdir(parents=True)
        shutil.copy(source / "policy-seed0.msgpack", folder)
    report = ablations.main(["--parts", "risk", "--scenes", "curved_road", "--risk-levels", "mean",
                             "cvar:0.5", "--risk-steps", "2048", "--checkpoints", str(ck), "--out", str(tmp_path)])
    rows = report["risk_levels"]["curved_road"]
    assert set(rows["levels"]) == {"mean", "cvar:0.5"} and set(rows["planners"]) == {"fixed", "naive", "aware"}
    for s in list(rows["levels"].values()) + list(rows["planners"].values()):
        assert s["episodes"] > 0 and 0.0 <= s["collision_pct"] <= 100.0 and s["v_bar"] > 0.0
    assert any(s["pareto"] for s in rows["levels"].values())
    saved = json.loads((tmp_path / "risk_levels.json").read_text())
    assert saved["results"]["curved_road"]["levels"]["mean"]["policy"].endswith("qr-dqn/seed0/policy-seed0.msgpack")
    assert (tmp_path / "risk_pareto.png").stat().st_size > 10_000
    assert not (tmp_path / "ablations.json").exists()  # the other parts did not run

    empty = tmp_path / "empty"
    report = ablations.main(["--parts", "risk", "--scenes", "curved_road", "--risk-levels", "cvar:0.1",
                             "--risk-steps", "128", "--checkpoints", str(empty), "--out", str(tmp_path / "out")])
    assert report["risk_levels"]["curved_road"]["levels"] == {"cvar:0.1": None}
    assert "missing: train it with python -m jaxocc.train --agent cqr-dqn-pi" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--parts", "risky"], "unknown part"),
    (["--parts", "risk", "--risk-levels", "cvar:2"], "cvar level must be in"),
    (["--parts", "risk", "--risk-steps", "0"], "--risk-steps must be > 0"),
])
def test_bad_risk_arguments(argv, message, capsys):
    with pytest.raises(SystemExit):
        ablations.main(argv)
    assert message in capsys.readouterr().err


@pytest.mark.slow
def test_differentiable_parts_write_results_and_a_rerun_keeps_them(tmp_path, capsys):
    """Sensitivity and worst case for the fixed planner (short settings); a rerun with the same
    arguments keeps both parts' results, one with other --keys redoes the sensitivity only."""
    argv = ["--parts", "sensitivity", "worst-case", "--scenes", "pedestrian_crossing", "--policies", "fixed",
            "--keys", "2", "--steps", "10", "--grid", "3", "--search-iters", "3", "--no-sumo", "--out", str(tmp_path)]
    report = ablations.main(argv)
    row = report["sensitivity"]["pedestrian_crossing"]["fixed"]
    assert set(row["d_return"]) == {"occluder_gap", "ped_speed", "ped_spawn_time", "ped_spawn_depth"}
    assert all(np.isfinite(v) for v in row["d_return"].values())
    assert row["rollouts"] == {"gradient": 2, "grid_sweep": 2 * 3 * 4}
    wc = report["worst_case"]["pedestrian_crossing"]["fixed"]
    assert len(wc["smooth_survival_trace"]) == 4 and pathlib.Path(wc["png"]).is_file()
    assert (tmp_path / "ablation_sensitivity.png").is_file()
    saved = json.loads((tmp_path / "ablations.json").read_text())
    assert saved["sensitivity"] == json.loads(json.dumps(report["sensitivity"]))
    capsys.readouterr()

    again = ablations.main(argv)
    out = capsys.readouterr().out
    assert "sensitivity: kept" in out and "worst case: kept" in out
    assert again["sensitivity"] == saved["sensitivity"] and again["worst_case"] == saved["worst_case"]

    # another --grid for the sensitivity alone: it is redone, and the worst case is kept as it was
    # (the grid, not --keys: the same shapes, so the gradient comes from the tests' compilation cache)
    argv[argv.index("worst-case")] = "sensitivity"
    argv[argv.index("--grid") + 1] = "4"
    other = ablations.main(argv)
    assert "sensitivity: kept" not in capsys.readouterr().out
    assert other["sensitivity"]["pedestrian_crossing"]["fixed"]["rollouts"] == {"gradient": 2, "grid_sweep": 2 * 4 * 4}
    saved_again = json.loads((tmp_path / "ablations.json").read_text())
    assert saved_again["worst_case"] == saved["worst_case"]
    assert saved_again["part_args"]["worst_case"] == saved["part_args"]["worst_case"]
    assert saved_again["part_args"]["sensitivity"]["grid"] == "4"
