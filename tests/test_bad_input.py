"""Bad input, as a new user and as an adversary would try it: each gets a clear error (the CLI's
exit code 2 and message, or the API's exception type and text) before any work is lost."""
import json
import pathlib
import subprocess
import sys
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import serialization

import jaxocc
from jaxocc.agents import policies
from jaxocc.evaluation import evaluate
from jaxocc.training import checkpoints, cli, run
from jaxocc.training.config import RunConfig, loop_dict

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "checkpoints/pedestrian_crossing/dqn/seed0/policy-seed0.msgpack"


def _exit(main, argv, capsys):
    """(exit code, stderr) of a CLI main(argv)."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    return info.value.code, capsys.readouterr().err


def test_the_readme_sumo_import_works():
    from sumo_bridge import SumoEnv

    assert SumoEnv.__module__ == "sumo_bridge.env"


# ------------------------------------------------------------------ an unwritable output place
@pytest.fixture
def unwritable(tmp_path):
    """A folder that cannot be made: its parent is a regular file (works as root too)."""
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    return blocker / "out"


def test_train_refuses_an_unwritable_out_before_training(unwritable, capsys):
    code, err = _exit(cli.main, ["--agent", "dqn", "--out", str(unwritable), "--no-progress"], capsys)
    assert code == 2 and f"cannot write to {unwritable}" in err


def test_evaluate_refuses_an_unwritable_out_before_the_rollout(unwritable, capsys, monkeypatch):
    ran = []
    monkeypatch.setattr(evaluate, "evaluation_log", lambda *a, **k: ran.append(1))
    code, err = _exit(evaluate.main, ["--policy", "fixed", "--steps", "64", "--out", str(unwritable / "r.json")],
                      capsys)
    assert code == 2 and "cannot write to" in err and not ran


def test_eval_sumo_refuses_an_unwritable_out(unwritable, capsys):
    from benchmarks import eval_sumo

    code, err = _exit(eval_sumo.main, ["--agents", "fixed", "--episodes", "1", "--out", str(unwritable)], capsys)
    assert code == 2 and f"cannot write to {unwritable}" in err


# ------------------------------------------------------------------ malformed policy files
def _payload():
    return serialization.msgpack_restore(SHIPPED.read_bytes())


def _with_header(payload, **changes):
    header = json.loads(payload["header"])
    for k, v in changes.items():
        if v is None:
            header.pop(k)
        else:
            header[k] = v
    return dict(payload, header=json.dumps(header))


MALFORMED = {
    "no agent": (lambda p: _with_header(p, agent=None), "header has no agent"),
    "no params": (lambda p: {k: v for k, v in p.items() if k != "params"}, "has no params"),
    "no table": (lambda p: {k: v for k, v in p.items() if k != "table"}, "has no table"),
    "header a list": (lambda p: dict(p, header=json.dumps([1, 2])), "header is a list"),
    "a list": (lambda p: [1, 2, 3], "holds a list"),
    "unknown agent": (lambda p: _with_header(p, agent="ppo"), "do not fit agent 'ppo'"),
    "params of another net": (lambda p: dict(p, params={"x": np.zeros(3)}), "do not fit agent 'dqn'"),
}


@pytest.mark.parametrize("case", MALFORMED)
def test_a_malformed_policy_file_gives_policy_file_error(case, tmp_path, capsys):
    change, message = MALFORMED[case]
    path = tmp_path / "bad.msgpack"
    path.write_bytes(serialization.msgpack_serialize(change(_payload())))
    with pytest.raises(policies.PolicyFileError, match=message) as info:
        policies.load(path)
    assert str(path) in str(info.value)
    code, err = _exit(evaluate.main, ["--policy", str(path), "--steps", "64"], capsys)
    assert code == 2 and message in err


def test_eval_sumo_refuses_a_malformed_policy_file(tmp_path):
    path = tmp_path / "bad.msgpack"
    path.write_bytes(serialization.msgpack_serialize(MALFORMED["no params"][0](_payload())))
    done = subprocess.run([sys.executable, "-m", "benchmarks.eval_sumo", "--policy", f"x={path}", "--scenes",
                           "pedestrian_crossing", "--episodes", "1", "--out", str(tmp_path / "o")],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "has no params" in done.stderr


def _checkpoint(path, **payload):
    base = {"format": checkpoints.CHECKPOINT_FORMAT, "version": checkpoints.CHECKPOINT_VERSION,
            "config": json.dumps(RunConfig(agent="dqn").to_json(), sort_keys=True), "chunks_done": 1,
            "loop": json.dumps(loop_dict(RunConfig(agent="dqn").loop_config())), "leaves": {}}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(serialization.msgpack_serialize({k: v for k, v in {**base, **payload}.items() if v is not None}))


@pytest.mark.parametrize("payload, message", [
    ({"leaves": None}, "has no leaves"),
    ({"config": "[1, 2"}, "its config is not JSON"),
    ({"chunks_done": "one"}, "malformed"),
    ({"leaves": {"0": np.zeros(3)}}, "holds 1 arrays where this run has"),
    ("one leaf a string", "is missing or not an array"),
])
def test_a_malformed_checkpoint_gives_checkpoint_error(tmp_path, capsys, payload, message):
    out = tmp_path / "run"
    if payload == "one leaf a string":  # the right number of arrays, one of them not an array
        n = len(jax.tree.leaves(run.Run(RunConfig(agent="dqn")).template()))
        payload = {"leaves": {str(i): "x" if i == 0 else np.zeros(1) for i in range(n)}}
    _checkpoint(out / "checkpoint.msgpack", **payload)
    code, err = _exit(cli.main, ["--agent", "dqn", "--out", str(out), "--resume", "--no-progress"], capsys)
    assert code == 2 and message in err


def test_resume_mismatch_names_the_values_in_force(tmp_path, capsys):
    out = tmp_path / "run"
    _checkpoint(out / "checkpoint.msgpack")  # trained with the default lr
    code, err = _exit(cli.main, ["--agent", "dqn", "--out", str(out), "--resume", "--set", "lr=1e-5",
                                 "--no-progress"], capsys)
    assert code == 2 and "lr: checkpoint 0.0005, now 1e-05" in err


def test_a_checkpoint_from_before_0_5_resumes_only_at_the_ratio_it_trained_at(tmp_path, capsys):
    """A checkpoint without a loop record was written when a driving run's default was 1 update
    per vector step: resumed under today's default (4) it is refused, naming both; with
    `--set updates_per_step=1` its config matches and the load goes on (to its arrays: none here)."""
    out = tmp_path / "run"
    _checkpoint(out / "checkpoint.msgpack", loop=None)
    code, err = _exit(cli.main, ["--agent", "dqn", "--out", str(out), "--resume", "--no-progress"], capsys)
    assert code == 2 and "updates_per_step: checkpoint 1, now 4" in err and "--set NAME=VALUE" in err
    code, err = _exit(cli.main, ["--agent", "dqn", "--out", str(out), "--resume", "--set", "updates_per_step=1",
                                 "--no-progress"], capsys)
    assert code == 2 and "holds 0 arrays where this run has" in err
    _checkpoint(out / "checkpoint.msgpack", loop=json.dumps({"updates_per_step": 4}))
    code, err = _exit(cli.main, ["--agent", "dqn", "--out", str(out), "--resume", "--no-progress"], capsys)
    assert code == 2 and "its config or loop record is malformed" in err


def test_a_step_count_that_is_not_whole_chunks_is_said(tmp_path, capsys):
    out = tmp_path / "run"
    _checkpoint(out / "checkpoint.msgpack")  # a run is there: refused after the note, before training
    code, err = _exit(cli.main, ["--agent", "dqn", "--steps", "100", "--out", str(out), "--no-progress"], capsys)
    assert code == 2 and "--steps 100 trains 4,000 env steps per seed" in err and "already holds a run" in err
    assert RunConfig(agent="dqn", steps=4000).steps_trained == 4000
    assert RunConfig(agent="dqn", steps=100, chunk=10, settings=(("num_envs", 4),)).steps_trained == 120


# ------------------------------------------------------------------ the JAX env's API
@pytest.fixture(scope="module")
def crossing_state():
    env = jaxocc.make("pedestrian_crossing")
    params = env.make_params(difficulty=5)
    return env, params, env.reset(jax.random.PRNGKey(0), params)[1]


@pytest.mark.parametrize("action", [jnp.array(8.0), jnp.array([8.0]), jnp.array([8.0, 0.0, 1.0]),
                                    jnp.zeros((2, 2))])
def test_a_wrong_action_shape_is_refused_eagerly_under_jit_and_vmap(crossing_state, action):
    env, params, state = crossing_state
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step_env(None, state, action, params)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        jax.jit(env.step)(jax.random.PRNGKey(1), state, action, params)
    states = jax.tree.map(lambda x: jnp.stack([x, x]), state)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        jax.vmap(env.step_env, in_axes=(None, 0, None, None))(None, states, action, params)


def test_checked_mode_gives_one_clear_error(capfd):
    env = jaxocc.make("pedestrian_crossing", checked=True)
    params = env.make_params()
    _, state = env.reset(jax.random.PRNGKey(0), params)
    nan = jnp.array([jnp.nan, 0.0])
    with pytest.raises(jaxocc.InvalidActionError, match="^jaxocc: the action contains NaN or inf"):
        env.step_env(None, state, nan, params)  # eager: the clear error directly
    with pytest.raises(jaxocc.InvalidActionError, match="^jaxocc: the action contains NaN or inf"):
        with jaxocc.clear_errors():  # under the user's own jit
            jax.block_until_ready(jax.jit(env.step)(jax.random.PRNGKey(1), state, nan, params))
    assert "jax.debug.callback failed" not in capfd.readouterr().err


@pytest.mark.parametrize("difficulty", ["3", None, True, 2.5, 0, 6, [3]])
def test_a_bad_difficulty_is_a_value_error(difficulty):
    with pytest.raises(ValueError, match="difficulty must be an int in 1..5"):
        jaxocc.make("curved_road").make_params(difficulty=difficulty)


def test_a_step_after_the_end_is_a_no_op(crossing_state):
    env, params, state = crossing_state
    # Drive into a pedestrian standing in the lane: a collision ends the episode.
    peds = state.peds.replace(waypoints=jnp.tile(jnp.array([[8.0, 0.0]]), (4, state.peds.waypoints.shape[1], 1)), t0=jnp.zeros(4))
    state = state.replace(peds=peds)
    obs, ended, r, terminated, info = env.step_env(None, state, jnp.array([10.0, 0.0]), params)
    assert bool(terminated) and bool(info["collision"]) and not bool(info["episode_over"])
    obs2, after, r2, terminated2, info2 = env.step_env(None, ended, jnp.array([10.0, 0.0]), params)
    assert bool(terminated2) and float(r2) == 0.0 and bool(info2["episode_over"]) and not bool(info2["collision"])
    for a, b in zip(jax.tree.leaves(ended), jax.tree.leaves(after)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # The ended state observed again: the same scene, its previous-OGM frame now the current one.
    obs, obs2 = np.asarray(obs), np.asarray(obs2)
    np.testing.assert_array_equal(obs[..., [0, 2, 3]], obs2[..., [0, 2, 3]])
    np.testing.assert_array_equal(obs2[..., 1], obs2[..., 0])
    # The auto-resetting step starts a new episode instead.
    _, fresh, _, _, _, _ = env.step(jax.random.PRNGKey(3), ended, jnp.array([10.0, 0.0]), params)
    assert int(fresh.t) == 0 and not bool(fresh.terminated)  # restarted within the step


# ------------------------------------------------------------------ the SUMO env
def test_sumo_env_difficulty_step_after_end_and_closed(tmp_path, monkeypatch):
    from sumo_bridge import SumoEnv

    monkeypatch.setenv("JAXOCC_SUMO_CACHE", str(tmp_path))
    for bad in ("3", None, True):
        with pytest.raises(ValueError, match="difficulty must be an int in 1..5"):
            SumoEnv("curved_road", difficulty=bad)
    env = SumoEnv("curved_road", difficulty=1, cache=tmp_path)
    try:
        env.reset(seed=0)
        for _ in range(int(env.params.max_steps) + 1):
            obs, r, terminated, truncated, info = env.step([0.0, 0.0])  # stand until the time limit
            if terminated or truncated:
                break
        assert truncated and not info["episode_over"]
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            obs2, r2, terminated2, truncated2, info2 = env.step([10.0, 0.0])
        assert any("after the episode ended" in str(w.message) for w in caught)
        assert r2 == 0.0 and truncated2 and not terminated2 and info2["episode_over"]
        np.testing.assert_array_equal(obs[..., [0, 2, 3]], obs2[..., [0, 2, 3]])
        np.testing.assert_array_equal(obs2[..., 1], obs2[..., 0])
    finally:
        env.close()
    with pytest.raises(RuntimeError, match="this SumoEnv is closed"):
        env.step([1.0, 0.0])


# ------------------------------------------------------------------ the test command itself
def test_the_default_test_command_skips_slow_tests_and_ci_runs_them():
    def collected(*args):
        done = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", *args, "tests/test_train.py"],
                              cwd=ROOT, capture_output=True, text=True, timeout=300)
        return done.stdout

    default, everything = collected(), collected("-m", "")
    assert "deselected" in default and "deselected" not in everything
    assert 'pytest -q -m ""' in (ROOT / ".ci/run").read_text()
