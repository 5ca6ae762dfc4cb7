"""The SAC family on a tiny continuous control task, and its pieces."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct
from gymnax.environments import spaces

from jaxocc import agents
from jaxocc.agents import losses, sac
from jaxocc.agents.networks import Encoder, TwinQuantileCritic
from jaxocc.sim.environment import Environment
from jaxocc.training.loop import Loop, LoopConfig


@struct.dataclass
class ReachParams:
    max_steps: int = 10
    gain: float = 0.5  # m per step at |a| = 1


@struct.dataclass
class ReachState:
    x: jnp.ndarray
    t: jnp.ndarray


class Reach(Environment):
    """A point on a line, x0 ~ U(-2, 2); action a in [-1, 1] moves it by gain * a; reward -|x'|
    per step; 10 steps (a truncation). The optimum heads for 0 at full speed and stays there."""

    def check_params(self, params):
        return params

    @property
    def default_params(self):
        return ReachParams()

    def action_space(self, params):
        return spaces.Box(jnp.array([-1.0]), jnp.array([1.0]), (1,))

    def observation_space(self, params):
        return spaces.Box(-1.5, 1.5, (1,))

    def initial_state(self, key, params):
        return ReachState(x=jax.random.uniform(key, minval=-2.0, maxval=2.0), t=jnp.int32(0))

    def observe(self, state, params, first=False):
        return jnp.stack([state.x / 2.0]), state

    def transition(self, key, state, action, params):
        x = jnp.clip(state.x + params.gain * jnp.clip(action[0], -1.0, 1.0), -3.0, 3.0)
        t = state.t + 1
        truncated = t >= params.max_steps
        info = {"terminated": jnp.bool_(False), "truncated": truncated, "collision": jnp.bool_(False)}
        return ReachState(x=x, t=t), -jnp.abs(x), jnp.bool_(False), info


def greedy_return(agent, actor_params, starts):
    params = ReachParams()
    x = jnp.asarray(starts)
    total = jnp.zeros_like(x)
    for _ in range(params.max_steps):
        a = agent.act(actor_params, (x / 2.0)[:, None])
        x = jnp.clip(x + params.gain * jnp.clip(a[:, 0], -1.0, 1.0), -3.0, 3.0)
        total = total - jnp.abs(x)
    return np.asarray(total), np.asarray(x)


def train_reach(name, vector_steps=1000, seed=0, **overrides):
    env, params = Reach(), ReachParams()
    agent = agents.make(name, env, params, **{"features": 64, "warmup_steps": 1000, "lr": 1e-3,
                                              "gamma": 0.9, **overrides})
    loop = Loop(env, params, agent, LoopConfig(num_envs=16, batch_size=128, buffer_size=20_000,
                                               learning_starts=1000, updates_per_step=2))
    ts = loop.init(jax.random.PRNGKey(seed))
    ts, _ = jax.jit(loop.train_chunk, static_argnums=1)(ts, vector_steps)
    return agent, ts


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sac", "cqr-sac-pi"])
def test_sac_and_cqr_sac_solve_reach_within_16k_env_steps(name):
    """Within 16k env steps (2k updates) the deterministic policy returns within 0.6 of the
    optimum from every start and ends within 0.25 m of the origin (standing still: -10 |x0|)."""
    kw = {} if name == "sac" else {"n_quantiles": 8}
    agent, ts = train_reach(name, **kw)
    starts = np.linspace(-2.0, 2.0, 9)
    ret, final = greedy_return(agent, ts.agent.actor, starts)
    optimum = -np.array([sum(max(abs(x) - 0.5 * k, 0.0) for k in range(1, 11)) for x in starts])
    assert np.all(ret > optimum - 0.6), (ret, optimum)
    assert np.all(np.abs(final) < 0.25), final


def test_cqr_sac_tau_learns_to_move_towards_the_goal():
    """The tau target values holding one action for ever (Z(s,a) = r + gamma Z(s',a)); holding
    full speed overshoots the origin, so it learns a slower approach than the optimum. It still
    halves the cost of standing still from every start at least 1 m away."""
    agent, ts = train_reach("cqr-sac-tau", n_quantiles=8)
    starts = np.array([-2.0, -1.5, -1.0, 1.0, 1.5, 2.0])
    ret, _ = greedy_return(agent, ts.agent.actor, starts)
    assert np.all(ret > -10.0 * np.abs(starts) / 2), ret


def test_squashed_sample_log_prob_matches_change_of_variables():
    mean, log_std = jnp.array([[0.3, -0.5]]), jnp.array([[-0.2, 0.1]])
    a, log_pi = sac.squashed_sample(mean, log_std, jax.random.PRNGKey(0))
    u = jnp.arctanh(a)
    std = jnp.exp(log_std)
    density = jnp.exp(-0.5 * ((u - mean) / std) ** 2) / (std * jnp.sqrt(2 * jnp.pi)) / (1 - a ** 2)
    np.testing.assert_allclose(np.asarray(log_pi), np.log(np.prod(np.asarray(density), -1)), rtol=1e-4)
    assert np.all(np.abs(np.asarray(a)) < 1)


def test_twin_critics_are_independent_and_lower_critic_picks_per_sample():
    net = TwinQuantileCritic(n_quantiles=4, features=8)
    obs, act = jnp.ones((3, 5)), jnp.zeros((3, 2))
    p = net.init(jax.random.PRNGKey(0), obs, act)
    z = net.apply(p, obs, act)
    assert z.shape == (2, 3, 4) and not np.allclose(z[0], z[1])
    z = jnp.array([[[0.0, 10.0], [-5.0, 1.0]], [[1.0, 2.0], [-1.0, 0.0]]])  # (2 critics, 2 samples, 2)
    np.testing.assert_array_equal(losses.lower_critic(z, "mean"), [[1.0, 2.0], [-5.0, 1.0]])
    np.testing.assert_array_equal(losses.lower_critic(z, "q1"), [[0.0, 10.0], [-5.0, 1.0]])


def test_a_shared_critic_encoder_feeds_two_independent_heads_and_trains():
    obs, act = jnp.ones((3, 5)), jnp.zeros((3, 2))
    net = TwinQuantileCritic(n_quantiles=4, features=8, shared_encoder=True)
    p = net.init(jax.random.PRNGKey(0), obs, act)
    assert set(p["params"]) == {"Encoder_0", "VmapQuantileHead_0"}  # one encoder, the heads stacked
    one = Encoder(8).init(jax.random.PRNGKey(0), obs)["params"]  # the encoder is one, not stacked
    assert jax.tree.map(jnp.shape, p["params"]["Encoder_0"]) == jax.tree.map(jnp.shape, one)
    z = net.apply(p, obs, act)
    assert z.shape == (2, 3, 4) and not np.allclose(z[0], z[1])
    separate = TwinQuantileCritic(n_quantiles=4, features=8).init(jax.random.PRNGKey(0), obs, act)
    count = lambda tree: sum(x.size for x in jax.tree.leaves(tree))  # noqa: E731
    assert count(p) < count(separate)
    # through the agent: the setting builds it, an update changes the shared encoder and both heads
    env, params = Reach(), ReachParams()
    agent = agents.make("qr-sac", env, params, n_quantiles=4, features=8, critic_encoder="shared")
    o = jnp.array([[0.5], [-0.2]])
    state = agent.init(jax.random.PRNGKey(0), o)
    batch = {"obs": o, "next_obs": o * 0.5, "action": jnp.array([[0.7], [-0.3]]),
             "reward": jnp.array([1.0, -1.0]), "terminated": jnp.array([False, True])}
    new, loss = agent.update(state, batch, jax.random.PRNGKey(1))
    assert np.isfinite(float(loss))
    for part in ("Encoder_0", "VmapQuantileHead_0"):
        before, after = jax.tree.leaves(state.critic["params"][part]), jax.tree.leaves(new.critic["params"][part])
        assert any(not np.allclose(a, b) for a, b in zip(before, after)), part
    with pytest.raises(ValueError, match="unknown critic_encoder 'both'; valid: separate, shared"):
        agents.make("qr-sac", env, params, critic_encoder="both")


def test_tau_target_has_no_entropy_term_and_uses_the_stored_action():
    env, params = Reach(), ReachParams()
    obs = jnp.array([[0.5], [-0.2]])
    batch = {"obs": obs, "next_obs": obs * 0.5, "action": jnp.array([[0.7], [-0.3]]),
             "reward": jnp.array([1.0, -1.0]), "terminated": jnp.array([False, True])}
    for target in ("pi", "tau"):
        agent = agents.make("cqr-sac-" + target, env, params, n_quantiles=4, features=8, init_alpha=5.0)
        state = agent.init(jax.random.PRNGKey(0), obs)
        key = jax.random.PRNGKey(1)
        got = agent.critic_loss(state.critic, state, batch, key)
        z_next = agent.critic.apply(state.target_critic, batch["next_obs"], batch["action"])
        tgt = losses.td_target(batch["reward"], 0.95, batch["terminated"], losses.lower_critic(z_next, "q1"))
        z = agent.critic.apply(state.critic, obs, batch["action"])
        want = sum(jnp.mean(jax.vmap(losses.quantile_huber_loss)(z[i], tgt)) for i in range(2))
        if target == "tau":
            np.testing.assert_allclose(float(got), float(want), rtol=1e-5)
        else:  # pi samples a' and subtracts alpha log pi: another target
            assert abs(float(got) - float(want)) > 1e-3


def test_the_mean_pi_action_bootstraps_the_actor_s_deterministic_action_without_entropy():
    """pi_action='mean': the target is r + gamma Z(s', tanh(mean(s'))), hand-built here, the same
    for any key (nothing is sampled) and independent of alpha."""
    env, params = Reach(), ReachParams()
    obs = jnp.array([[0.5], [-0.2]])
    batch = {"obs": obs, "next_obs": obs * 0.5, "action": jnp.array([[0.7], [-0.3]]),
             "reward": jnp.array([1.0, -1.0]), "terminated": jnp.array([False, True])}
    agent = agents.make("cqr-sac-pi", env, params, n_quantiles=4, features=8, init_alpha=5.0, pi_action="mean")
    state = agent.init(jax.random.PRNGKey(0), obs)
    a_next = jnp.tanh(agent.actor.apply(state.actor, batch["next_obs"])[0])
    z_next = agent.critic.apply(state.target_critic, batch["next_obs"], a_next)
    tgt = losses.td_target(batch["reward"], 0.95, batch["terminated"], losses.lower_critic(z_next, "q1"))
    z = agent.critic.apply(state.critic, obs, batch["action"])
    want = sum(jnp.mean(jax.vmap(losses.quantile_huber_loss)(z[i], tgt)) for i in range(2))
    for key in (1, 2):
        got = agent.critic_loss(state.critic, state, batch, jax.random.PRNGKey(key))
        np.testing.assert_allclose(float(got), float(want), rtol=1e-5)
    hot = state._replace(log_alpha=jnp.log(jnp.float32(50.0)))
    np.testing.assert_allclose(float(agent.critic_loss(state.critic, hot, batch, jax.random.PRNGKey(1))),
                               float(want), rtol=1e-5)
    with pytest.raises(ValueError, match="valid: sampled, mean"):
        agents.config("cqr-sac-pi", pi_action="mode")
    with pytest.raises(ValueError, match="needs the pi target"):
        agents.config("cqr-sac-tau", pi_action="mean")


def test_bad_sac_config():
    with pytest.raises(ValueError, match="polyak"):
        agents.config("qr-sac", polyak=0.0)
    with pytest.raises(ValueError, match="high > low"):
        sac.SAC(agents.config("sac"), (1.0,), (0.0,))
    with pytest.raises(ValueError, match="agent 'cqr-sac-tau' has target='tau'"):
        agents.config("cqr-sac-tau", target="pi")


def test_target_entropy_is_a_setting_per_action_dimension():
    """The temperature's target entropy: -|A| by default, target_entropy_per_dim x |A| when set,
    and it is what the temperature loss pushes log pi towards."""
    low, high = (-6.0, -1.5), (15.0, 1.5)
    assert sac.SAC(agents.config("cqr-sac-pi"), low, high).target_entropy == -2.0
    agent = sac.SAC(agents.config("cqr-sac-pi", target_entropy_per_dim=-3.0), low, high)
    assert agent.target_entropy == -6.0
    # log pi above -target (entropy below target) raises alpha: the loss falls as log_alpha grows.
    grad = jax.grad(losses.sac_temperature_loss)(jnp.float32(0.0), jnp.full((8,), 7.0), agent.target_entropy)
    assert float(grad) < 0.0
    grad = jax.grad(losses.sac_temperature_loss)(jnp.float32(0.0), jnp.full((8,), 5.0), agent.target_entropy)
    assert float(grad) > 0.0
    with pytest.raises(ValueError, match="target_entropy_per_dim must be a finite number"):
        agents.config("qr-sac", target_entropy_per_dim=float("nan"))
