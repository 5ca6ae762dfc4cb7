"""The evaluation metrics on a crafted episode log, computed by hand."""
import math
import pathlib

import numpy as np
import pytest

import jaxocc
from jaxocc.agents import policies
from jaxocc.evaluation import evaluate, metrics
from jaxocc.sim import ogm

# Two envs over five steps. env 0: an episode that ends in a collision at t = 1 (return 1 + 2),
# then one cut off by the time limit at t = 4 (return 3 + 4 + 5). env 1: one that reaches the end
# of the road at t = 1 (return 10 + 0), then an unfinished tail (t = 2..4), left out.
LOG = {
    "reward": np.array([[1, 10], [2, 0], [3, 1], [4, 1], [5, 1]], float),
    "done": np.array([[0, 0], [1, 1], [0, 0], [0, 0], [1, 0]], bool),
    "collision": np.array([[0, 0], [1, 0], [0, 0], [0, 0], [0, 0]], bool),
    "success": np.array([[0, 0], [0, 1], [0, 0], [0, 0], [0, 0]], bool),
    "truncated": np.array([[0, 0], [0, 0], [0, 0], [0, 0], [1, 0]], bool),
    "speed": np.array([[1, 2], [3, 4], [5, 6], [7, 8], [9, 10]], float),
    "accel": np.array([[-4, 0], [-2, 1], [0, 2], [1, 3], [2, 4]], float),
}


def test_metrics_by_hand():
    ep = metrics.episodes(LOG)
    assert sorted(ep["return"].tolist()) == [3.0, 10.0, 12.0]
    s = metrics.summarise(LOG)
    assert s["episodes"] == 3 and s["steps"] == 10
    assert s["r_bar"] == pytest.approx(25 / 3)
    assert s["collision_pct"] == pytest.approx(100 / 3)
    assert s["success_pct"] == pytest.approx(100 / 3)
    assert s["v_bar"] == pytest.approx(5.5)
    # sorted accelerations -4 -2 0 0 1 1 2 2 3 4; the 5th percentile sits at 0.45 of the way
    # from the first to the second (linear interpolation): -4 + 0.45 * 2
    assert s["a5"] == pytest.approx(-3.1)
    # the interval over episodes: 1.96 * std(3, 10, 12; ddof 1) / sqrt(3)
    assert s["r_bar_ci95"] == pytest.approx(1.959964 * np.std([3, 10, 12], ddof=1) / math.sqrt(3))
    lo, hi = s["collision_pct_ci95"]
    assert lo < 100 / 3 < hi and 0 <= lo and hi <= 100


def test_over_seeds():
    a, b = metrics.summarise(LOG), dict(metrics.summarise(LOG), r_bar=25 / 3 + 2.0)
    out = metrics.over_seeds([a, b])
    assert out["r_bar"] == pytest.approx(25 / 3 + 1.0)
    # two seeds: the bootstrap means are r, r + 1 or r + 2, so the 95% interval is their extremes
    assert out["r_bar_seeds_ci95"] == pytest.approx((25 / 3, 25 / 3 + 2.0))
    assert out["collision_pct_seeds_ci95"] == pytest.approx((a["collision_pct"],) * 2)  # equal seeds
    assert out["episodes"] == 6 and out["seeds"] == 2
    assert all(math.isnan(v) for v in metrics.over_seeds([a])["r_bar_seeds_ci95"])  # one seed: no interval
    assert metrics.seed_summary([a, b]) == out
    one = metrics.seed_summary([a])  # a table row of one seed: its own summary, a copy
    assert one == a and one is not a and "r_bar_seeds_ci95" not in one


def test_bootstrap_ci_of_three_seeds_is_seeded_and_inside_their_range():
    x = np.array([[1.0, 10.0], [2.0, 10.0], [6.0, 13.0]])
    lo, hi = metrics.bootstrap_ci(x)
    assert np.array_equal((lo, hi), metrics.bootstrap_ci(x))  # the same numbers, the same interval
    assert np.all(lo >= x.min(axis=0)) and np.all(hi <= x.max(axis=0)) and np.all(lo < x.mean(axis=0))
    assert np.all(hi > x.mean(axis=0))
    # each column is its own stratum: the second's interval does not depend on the first's values
    lo2, hi2 = metrics.bootstrap_ci(x[:, 1:])
    assert lo2[0] == pytest.approx(lo[1], abs=0.2) and hi2[0] == pytest.approx(hi[1], abs=0.2)


def test_evaluation_is_deterministic_for_a_seed_and_writes_json(tmp_path):
    a = evaluate.evaluate("naive", "curved_road", steps=640, seeds=2, out=tmp_path / "a.json")
    b = evaluate.evaluate("naive", "curved_road", steps=640, seeds=2)
    assert a["per_seed"] == b["per_seed"]
    assert a["per_seed"][0] != a["per_seed"][1]  # the seeds differ
    assert (tmp_path / "a.json").exists() and '"summary"' in (tmp_path / "a.json").read_text()


@pytest.mark.parametrize("kwargs, message", [
    (dict(policy="careful", scenario="curved_road"), "unknown planner 'careful'; valid planners: fixed, naive, aware"),
    (dict(policy="fixed", scenario="highway"), "unknown scenario"),
    (dict(policy="fixed", scenario="curved_road", steps=0), "steps must be > 0"),
])
def test_bad_evaluation_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        evaluate.evaluate(**kwargs)


def test_a_shipped_policy_is_refused_on_another_scene_or_grid():
    path = pathlib.Path(__file__).resolve().parents[1] / "checkpoints/pedestrian_crossing/dqn/seed0/policy-seed0.msgpack"
    env = jaxocc.make("curved_road")
    with pytest.raises(policies.PolicyFileError, match="trained on 'pedestrian_crossing'"):
        policies.policy_for(str(path), env, env.make_params(difficulty=5))
    crossing = jaxocc.make("pedestrian_crossing")
    small_grid = crossing.make_params(difficulty=5, grid=ogm.GridParams(size=16))
    with pytest.raises(policies.PolicyFileError, match=r"reads observations of shape \(32, 32, 4\)"):
        policies.policy_for(str(path), crossing, small_grid)
    act = policies.policy_for(str(path), crossing, crossing.make_params(difficulty=5))
    assert act(np.zeros((2, 32, 32, 4), np.float32)).shape == (2, 2)
