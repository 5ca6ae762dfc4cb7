"""benchmarks.initial_speed: collision rates binned by the ego's initial speed, on real episodes."""
import json
import subprocess
import sys

import jax
import numpy as np
import pytest
from conftest import refused

from benchmarks import initial_speed
from jaxocc.agents.policies import policy_for
from jaxocc.sim.env import make


def test_bins_count_each_episode_once_and_close_the_last():
    v0 = np.array([9.0, 10.0, 11.0, 17.0])
    collided = np.array([True, False, True, True])
    a, b = initial_speed.by_bin(v0, collided, np.array([8.5, 10.0, 17.0]))
    assert (a["episodes"], a["collisions"], a["collision_pct"]) == (1, 1, 100.0)
    assert (b["episodes"], b["collisions"]) == (3, 2)  # 10 opens the second bin, 17 closes it
    assert b["collision_pct"] == pytest.approx(200 / 3)
    lo, hi = b["collision_pct_ci95"]
    assert lo < 200 / 3 < hi


def test_the_fixed_planner_by_initial_speed(tmp_path):
    out = tmp_path / "speed.json"
    args = ["--scenario", "pedestrian_crossing", "--policies", "fixed", "--episodes", "24", "--out", str(out)]
    result = initial_speed.main(args)
    row = result["policies"]["fixed"]
    lo, hi = result["speed0_range"]
    assert [r["v0"][0] for r in row["bins"]][0] == pytest.approx(lo) and row["bins"][-1]["v0"][1] == pytest.approx(hi)
    assert sum(r["episodes"] for r in row["bins"]) == 24  # every initial speed lies in the scene's range
    assert row["collision_pct"] == pytest.approx(100 * sum(r["collisions"] for r in row["bins"]) / 24)
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    assert initial_speed.main(args)["policies"] == result["policies"]  # the same seed, the same episodes


@pytest.mark.slow
def test_the_speed_is_the_reset_s_and_collisions_end_the_count():
    """The initial speeds are those reset draws (not the last step's), and an ego that stops at
    once in an empty lane never collides."""
    env = make("curved_road")
    params = env.make_params(difficulty=5)
    keys = jax.random.split(jax.random.PRNGKey(3), 8)
    stop = lambda obs: jax.numpy.array([-6.0, 0.0])  # noqa: E731  brake to a standstill, stay
    v0, collided = initial_speed.episodes(stop, env, params, keys)
    reset_v = jax.vmap(lambda k: env.reset(jax.random.split(k)[0], params)[1].ego.v)(keys)
    np.testing.assert_allclose(v0, np.asarray(reset_v))
    assert not collided.any()
    _, fixed = initial_speed.episodes(policy_for("fixed", env, params), env, params, keys)
    assert fixed.dtype == bool and fixed.shape == (8,)


@pytest.mark.parametrize("args, message", [
    (["--scenario", "nowhere", "--policies", "fixed"], "unknown scenario"),
    (["--scenario", "curved_road", "--policies", "fixed", "--bins", "10", "9"], "increasing edges"),
    (["--scenario", "curved_road", "--policies", "fixed", "--bins", "10", "12"], "must span"),
    (["--scenario", "curved_road", "--policies", "reckless"], "unknown planner"),
    (["--scenario", "curved_road", "--policies", "checkpoints/pedestrian_crossing/qr-dqn/seed0/policy-seed0.msgpack"],
     "trained on 'pedestrian_crossing'"),
    (["--scenario", "curved_road", "--policies", "fixed", "--episodes", "0"], "--episodes must be > 0"),
])
def test_bad_input_exits_2(tmp_path, args, message, capsys):
    # in-process: `python -m` is tested below, once
    assert message in refused(initial_speed.main, [*args, "--out", str(tmp_path / "s.json")], capsys)
    assert not (tmp_path / "s.json").exists()


def test_the_module_entry_point_exits_2_on_bad_input(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "benchmarks.initial_speed", "--scenario", "nowhere", "--policies",
                           "fixed", "--out", str(tmp_path / "s.json")], capture_output=True, text=True)
    assert proc.returncode == 2 and "unknown scenario" in proc.stderr
