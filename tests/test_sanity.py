"""Standard tasks through the library's own loop: gymnax envs wrapped as jaxocc Environments, the
trainer's --env, a discrete policy exported and loaded, and the sanity benchmark (a short run)."""
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import refused

from benchmarks import sanity
from jaxocc.agents import policies
from jaxocc.sim import gymnax_env
from jaxocc.training import cli
from jaxocc.training.config import RunConfig


def test_a_wrapped_gymnax_env_splits_truncation_from_termination():
    env, params = gymnax_env.make("gymnax:Pendulum-v1")  # never terminates: every end is the time limit
    space = env.action_space(params)
    assert space.shape == (1,) and np.asarray(space.low).shape == (1,) and float(space.high[0]) == 2.0
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    step = jax.jit(env.step)
    for t in range(int(params.max_steps_in_episode)):
        obs, state, reward, terminated, truncated, info = step(jax.random.PRNGKey(t), state, jnp.zeros(1), params)
        assert not bool(terminated) and bool(truncated) == (t == params.max_steps_in_episode - 1)
        assert not bool(info["collision"])
    assert int(state.inner.time) == 0  # restarted after its last step
    env, params = gymnax_env.make("gymnax:CartPole-v1")  # a pole that falls terminates before the limit
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    for t in range(100):
        obs, state, reward, terminated, truncated, info = jax.jit(env.step)(jax.random.PRNGKey(t), state, 1, params)
        if bool(terminated):
            break
    assert bool(terminated) and not bool(truncated) and t < 100
    with pytest.raises(TypeError, match="params of gymnax:CartPole-v1 must be"):
        env.check_params(gymnax_env.make("Pendulum-v1")[1])


@pytest.mark.slow
def test_the_trainer_takes_a_gymnax_task_and_its_discrete_policy_loads(tmp_path, capsys):
    out = tmp_path / "run"
    cli.main(["--agent", "qr-dqn", "--env", "gymnax:CartPole-v1", "--steps", "2000", "--chunk", "125",
              "--out", str(out), "--no-progress"])
    run = json.loads((out / "run.json").read_text())["config"]
    assert run["scenario"] == "gymnax:CartPole-v1"
    assert RunConfig(agent="qr-dqn", scenario="gymnax:CartPole-v1").loop_config().obs_quantum == 0.0  # float32 obs
    policy = policies.load(out / "policy-seed0.msgpack")
    action = policy.act(jnp.zeros((3, 4)))
    assert action.shape == (3,) and set(np.asarray(action).tolist()) <= {0, 1}
    assert sanity.mean_return(policy, "gymnax:CartPole-v1", 4) >= 8.0  # a pole stands at least 8 steps
    err = refused(cli.main, ["--agent", "dqn", "--env", "gymnax:NoSuchEnv-v0", "--out", str(tmp_path / "x")], capsys)
    assert "unknown gymnax env 'NoSuchEnv-v0'; valid ids: CartPole-v1" in err
    err = refused(cli.main, ["--agent", "dqn", "--env", "CartPole-v1", "--out", str(tmp_path / "x")], capsys)
    assert "or gymnax:ENV-ID for a gymnax task" in err


def test_the_sanity_benchmark_refuses_bad_input(tmp_path, capsys):
    assert "valid agents" in refused(sanity.main, ["--agents", "ppo", "--out", str(tmp_path)], capsys)
    assert "--episodes must be > 0" in refused(sanity.main, ["--episodes", "0", "--out", str(tmp_path)], capsys)
    assert "lr must be" in refused(sanity.main, ["--set", "lr=-1", "--out", str(tmp_path)], capsys)


@pytest.mark.slow
def test_the_mean_agents_learn_cartpole_and_pendulum_in_a_short_run(tmp_path):
    """The benchmark's short version at the loop's default (one update per env step): DQN 30k env
    steps on CartPole (measured 201 on seed 0; a random policy about 20), SAC 8k on Pendulum
    (measured -144; a random policy about -1200). Lines well below those, above chance: learning broke."""
    sanity.main(["--agents", "dqn", "sac", "--cartpole-steps", "30000", "--pendulum-steps", "8000",
                 "--episodes", "20", "--out", str(tmp_path)])
    rows = {r["agent"]: r for r in json.loads((tmp_path / "sanity.json").read_text())["runs"]}
    assert rows["dqn"]["updates"] == 32_000 and rows["dqn"]["mean_return"] > 100
    assert rows["sac"]["updates"] == 8_000 and rows["sac"]["mean_return"] > -400
