"""benchmarks.values: each action's value under the agent's measure and the mean, along real
reference episodes of a shipped policy; bad input refused."""
import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import refused

from benchmarks import values

SHIPPED = "checkpoints/pedestrian_crossing/{}/seed0/policy-seed0.msgpack"  # the shipped study's seed 0
SAC_FILE = "checkpoints/pedestrian_crossing/sac/seed0/policy-seed0.msgpack"  # a real SAC policy file


def test_the_probe_writes_every_action_s_values_and_the_choice(tmp_path):
    result = values.main(["--policy", SHIPPED.format("cqr-dqn-pi"), "--episodes", "2", "--out", str(tmp_path)])
    on_disk = json.loads((tmp_path / "values-cqr-dqn-pi-pedestrian_crossing.json").read_text())
    assert on_disk["value"] == "q1" and on_disk["reference"] == "aware"
    assert (tmp_path / "values-cqr-dqn-pi-pedestrian_crossing.png").stat().st_size > 10_000
    for ep in result["episodes"]:
        assert 0 < len(ep["steps"]) <= 30 and ep["length"] == len(ep["steps"])
        for row in ep["steps"]:
            measure, mean = np.asarray(row["measure"]), np.asarray(row["mean"])
            assert measure.shape == mean.shape == (18,) and np.shape(row["actions"]) == (18, 2)
            assert row["chosen"] == int(np.argmax(measure))
            assert np.all(measure <= mean + 1e-3)  # q_1, the lowest quantile, is below the mean
    # The aware planner's first step starts at the episode's start.
    assert result["episodes"][0]["steps"][0]["t"] == 0


@pytest.mark.slow
def test_the_agent_drives_its_own_episodes_and_collisions_are_picked_out(tmp_path):
    """--reference agent: the reference's action at every step is the agent's own choice;
    --collisions: only episodes that end in a collision, at their last step."""
    result = values.main(["--policy", SHIPPED.format("cqr-dqn-pi"), "--reference", "agent", "--episodes", "2",
                          "--out", str(tmp_path)])
    assert result["reference"] == "agent" and (tmp_path / "values-cqr-dqn-pi-pedestrian_crossing-agent.json").exists()
    for ep in result["episodes"]:
        for row in ep["steps"]:
            np.testing.assert_allclose(row["reference_action"], row["actions"][row["chosen"]], atol=1e-6)
    curve = "checkpoints/curved_road/cqr-dqn-pi/seed0/policy-seed0.msgpack"  # 37.7% collisions (eval.json)
    result = values.main(["--policy", curve, "--reference", "agent", "--collisions", "--search", "32",
                          "--episodes", "2", "--out", str(tmp_path)])
    assert result["only_collisions"] and result["rolled_out"] == 32 and 2 <= result["collided"] <= 32
    assert len(result["episodes"]) == 2 and result["episodes"][0]["index"] < result["episodes"][1]["index"]
    for ep in result["episodes"]:
        assert ep["collision"] and ep["collision_step"] == ep["steps"][-1]["t"] == ep["length"] - 1
    assert (tmp_path / "values-cqr-dqn-pi-curved_road-agent-collisions.png").stat().st_size > 10_000


def test_bad_input_exits_2(tmp_path, capsys):
    # One case through `python -m` (the entry point's exit code); the rest call main in-process.
    done = subprocess.run([sys.executable, "-m", "benchmarks.values", "--policy", SAC_FILE, "--out", str(tmp_path)],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "the SAC family's files hold the actor only" in done.stderr and "--run" in done.stderr

    def refuse(*args):
        return refused(values.main, [*args, "--out", str(tmp_path)], capsys)
    assert "trained on 'pedestrian_crossing'" in refuse("--policy", SHIPPED.format("dqn"), "--scenario", "curved_road")
    assert "valid: fixed, naive, aware, agent" in refuse("--policy", SHIPPED.format("dqn"), "--reference", "ppo")
    assert "--search (2) must be at least --episodes (4)" in refuse(
        "--policy", SHIPPED.format("dqn"), "--collisions", "--search", "2", "--episodes", "4")
    junk = tmp_path / "junk.msgpack"
    junk.write_bytes(b"\x00nope")
    assert "not a readable jaxocc policy" in refuse("--policy", str(junk))
    assert "not a training run's folder" in refuse("--run", str(tmp_path))


@pytest.mark.slow
def test_a_sac_run_is_probed_through_its_checkpoint(tmp_path):
    run = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "jaxocc.train", "--agent", "cqr-sac-pi", "--scenario", "curved_road",
                    "--steps", "500", "--set", "num_envs=2", "--out", str(run), "--no-progress"], check=True)
    result = values.main(["--run", str(run), "--episodes", "1", "--out", str(tmp_path / "v")])
    assert result["agent"] == "cqr-sac-pi" and result["value"] == "q1" and result["alpha"] > 0
    for row in result["episodes"][0]["steps"]:
        actions = np.asarray(row["actions"])
        assert actions.shape == (7, 2) and row["chosen"] == 0  # the actor's action, then 6 speeds
        np.testing.assert_allclose(actions[1:, 1], actions[0, 1], atol=1e-5)  # at the actor's offset
        assert np.all(np.asarray(row["measure"]) <= np.asarray(row["mean"]) + 1e-3)
        assert len(row["actor_std"]) == 2 and min(row["actor_std"]) > 0 and np.isfinite(row["log_pi"])


def test_the_entropy_term_is_the_actors_expected_log_density():
    """A narrow actor at tanh's centre: tanh is the identity there, so E[log pi] is the Gaussian's
    own, -(1/2 + log sigma + log(2 pi) / 2) per dimension (16 samples: within 0.6)."""
    class Actor:
        @staticmethod
        def apply(params, obs):
            return jnp.zeros(obs.shape[:1] + (2,)), jnp.full(obs.shape[:1] + (2,), jnp.log(0.01))

    class Agent:
        actor = Actor()

    state = type("State", (), {"actor": None})()
    std, log_pi = (np.asarray(x) for x in values.sac_actor_stats(Agent(), state)(jnp.zeros((3, 4))))
    expected = 2 * (-0.5 - np.log(0.01) - 0.5 * np.log(2 * np.pi))
    assert log_pi.shape == (3,) and np.allclose(log_pi, expected, atol=0.6)
    np.testing.assert_allclose(std, 0.01, rtol=1e-6)


@pytest.mark.slow
def test_a_held_action_s_return_is_the_env_s_own_discounted_sum():
    """hold_returns against the env stepped by hand: the same action every step, rewards summed
    with gamma^t until the episode ends."""
    env = values.make("pedestrian_crossing")
    params = env.make_params(difficulty=5)
    _, state = env.reset(jax.random.PRNGKey(3), params)
    actions = jnp.array([[[-4.0, 0.0], [10.0, 0.5]]])  # (B=1, K=2, 2)
    batch = jax.tree.map(lambda x: x[None], state)
    held = np.asarray(values.hold_returns(env, params, batch, actions, 0.9, 6))
    step = jax.jit(lambda s, a: env.step_env(None, s, a, params))
    for k in range(2):
        s, total, discount = state, 0.0, 1.0
        for _ in range(6):
            _, s, r, done, _ = step(s, actions[0, k])
            total += discount * float(r)
            discount *= 0.9
            if bool(done):
                break
        np.testing.assert_allclose(held[0, k], total, rtol=1e-5, atol=1e-4)
    assert held[0, 0] < held[0, 1]  # braking to a stand earns less than driving on at 10 m/s


@pytest.mark.slow
def test_holds_are_written_per_probed_action(tmp_path):
    result = values.main(["--policy", SHIPPED.format("cqr-dqn-tau"), "--episodes", "1", "--holds",
                          "--out", str(tmp_path)])
    rows = result["episodes"][0]["steps"]
    assert all(len(row["hold"]) == 18 for row in rows)
    # The last step's holds earn at most one step's reward (<= 1 + v_lim = 11 at the crossing).
    assert max(rows[-1]["hold"]) <= 11.0 + 1e-3
