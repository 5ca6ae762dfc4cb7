import jax
import numpy as np
import pytest

from benchmarks.cliffwalk import SETTINGS, train, train_seeds
from jaxocc import agents
from jaxocc.agents import dqn, sac
from jaxocc.agents.networks import DiscreteQuantileNetwork
from jaxocc.sim import cliffwalk
from jaxocc.training.loop import LoopConfig

CLIFF = cliffwalk.CliffWalk()
# The mean-valued agents' tests train half of benchmarks.cliffwalk's 60 chunks of 250 vector steps
# (120k env steps): their paths and values are reached by then, in half the CI time. CQR-DQN's
# test keeps all 60: at 30 its greedy path had not reached the goal yet (measured, seed 0).
TEST_CHUNKS = 30


def test_registry_and_bad_config():
    assert set(agents.AGENTS) == {"sac", "qr-sac", "cqr-sac-pi", "cqr-sac-tau",
                                  "dqn", "qr-dqn", "cqr-dqn-pi", "cqr-dqn-tau"}
    assert agents.config("dqn").n_quantiles == 1 and agents.config("sac").n_quantiles == 1
    cfg = agents.config("cqr-dqn-tau")
    assert isinstance(cfg, dqn.DQNConfig) and (cfg.value, cfg.target) == ("q1", "tau")
    cfg = agents.config("cqr-sac-pi")
    assert isinstance(cfg, sac.SACConfig) and (cfg.value, cfg.target) == ("q1", "pi")
    with pytest.raises(ValueError, match="unknown agent 'dqn2'.*cqr-sac-tau.*cqr-dqn-pi"):
        agents.config("dqn2")
    with pytest.raises(ValueError, match="larger than the buffer"):
        LoopConfig(batch_size=512, buffer_size=100).validate()
    with pytest.raises(ValueError, match="valid values"):
        dqn.DQNConfig(value="best").validate()
    with pytest.raises(ValueError, match="agent 'qr-dqn' has value='mean'"):
        agents.config("qr-dqn", value="q1")
    # a conservative agent's value is its risk measure: q1 by default, another one on request
    assert agents.config("cqr-dqn-pi", value="cvar:0.1").value == "cvar:0.1"
    assert agents.config("cqr-dqn-pi", value="mean") == agents.config("qr-dqn")
    with pytest.raises(ValueError, match="agent 'cqr-dqn-pi' has target='pi'"):
        agents.config("cqr-dqn-pi", target="tau")
    with pytest.raises(ValueError, match="cvar level must be in"):
        agents.config("cqr-sac-tau", value="cvar:1.5")
    assert dqn.DQNConfig(value="cvar:0.25").validate().value == "cvar:0.25"
    with pytest.raises(ValueError, match="num_envs"):
        LoopConfig(num_envs=0).validate()
    with pytest.raises(ValueError, match="agent 'dqn' has n_quantiles=1"):
        agents.config("dqn", n_quantiles=32)
    with pytest.raises(ValueError, match="polyak: not dqn-family settings"):
        agents.config("qr-dqn", polyak=0.1)


def test_quantile_head_is_ascending():
    net = DiscreteQuantileNetwork(n_actions=3, n_quantiles=16, features=8)
    obs = jax.random.normal(jax.random.PRNGKey(0), (5, 12))
    z = net.apply(net.init(jax.random.PRNGKey(1), obs), obs)
    assert z.shape == (5, 3, 16)
    assert (np.diff(np.asarray(z), axis=-1) >= 0).all()  # q_1 is the lowest


def test_training_is_deterministic_for_a_seed():
    a = train("qr-dqn", 0.1, chunks=6, n_quantiles=8)[1]
    b = train("qr-dqn", 0.1, chunks=6, n_quantiles=8)[1]
    for x, y in zip(jax.tree.leaves(a.params), jax.tree.leaves(b.params)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["dqn", "qr-dqn"])
@pytest.mark.parametrize("slip, path", [(0.01, 1), (0.1, 2)])
def test_mean_valued_agents_take_the_paper_paths_and_learn_the_optimal_values(name, slip, path):
    """The paper's Figure 2: maximising the mean goes along the cliff (path 1) at p = 0.01 and
    keeps a row of margin (path 2) at p = 0.1; the values at S match value iteration."""
    agent, ts, params = train(name, slip, chunks=TEST_CHUNKS)
    got = cliffwalk.path_kind(CLIFF.greedy_path(lambda o: agent.greedy(ts.params, o), params), params)
    assert got == path
    start = CLIFF.obs(CLIFF.initial_state(None, params), params)
    learned = np.asarray(agent.values(ts.params, start))
    optimal = cliffwalk.optimal_values(params, gamma=SETTINGS["gamma"])[params.rows - 1, 0]
    assert abs(learned.max() - optimal.max()) < 1.5
    assert int(np.argmax(learned)) == int(np.argmax(optimal)) == cliffwalk.UP


@pytest.mark.slow
def test_cqr_dqn_keeps_a_row_of_margin_where_the_mean_goes_along_the_cliff():
    """At p = 0.01 maximising the mean takes path 1 (above); valuing by q_1 takes path 2, and
    q_1 at S lies below the mean-optimal value (it sees the risk of a fall). Over three seeds
    (one vmapped program): one seed alone is not a stable test, its path changed with the
    machine (seed 0 stood at S on one machine and took path 2 on another, seeds 1-3 took path 2
    on both), so at least two of three take path 2 and none goes along the cliff."""
    agent, states, params = train_seeds("cqr-dqn-pi", 0.01, 3)
    start = CLIFF.obs(CLIFF.initial_state(None, params), params)
    optimal = cliffwalk.optimal_values(params, gamma=SETTINGS["gamma"])[params.rows - 1, 0]
    paths = []
    for ts in states:
        paths.append(cliffwalk.path_kind(CLIFF.greedy_path(lambda o, ts=ts: agent.greedy(ts.params, o), params), params))
        q1 = np.asarray(agent.values(ts.params, start))
        assert q1.max() < optimal.max() - 1.0
    assert 1 not in paths and paths.count(2) >= 2, paths
