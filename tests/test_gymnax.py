"""gymnax compatibility: the driving envs and the cliff walk are gymnax Environments, gymnax's
wrappers run on them unchanged, and a PureJaxRL-style training loop learns the cliff walk."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnax.environments import environment, spaces
from gymnax.wrappers.purerl import FlattenObservationWrapper, LogWrapper

import jaxocc
from jaxocc.sim.cliffwalk import CliffParams, CliffWalk


@pytest.mark.parametrize("scene", sorted(jaxocc.SCENES))
def test_driving_env_is_a_gymnax_environment(scene):
    env = jaxocc.make(scene)
    params = env.make_params(difficulty=5)
    assert isinstance(env, environment.Environment)
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    space = env.observation_space(params)
    assert isinstance(space, spaces.Box) and obs.shape == space.shape
    assert bool(jnp.all(obs >= space.low)) and bool(jnp.all(obs <= space.high))
    act_space = env.action_space(params)
    assert act_space.shape == (2,) and env.num_actions == 2
    action = act_space.sample(jax.random.PRNGKey(1))
    assert bool(jnp.all(action >= act_space.low)) and bool(jnp.all(action <= act_space.high))
    out = env.step(jax.random.PRNGKey(2), state, action, params)
    assert len(out) == 6 and out[0].shape == space.shape and "final_observation" in out[5]
    # default params: the gymnax call without params
    assert env.reset(jax.random.PRNGKey(0))[0].shape == env.observation_space(env.default_params).shape


def test_gymnax_wrappers_track_our_episodes():
    """LogWrapper over FlattenObservationWrapper, vmapped: its episode returns are ours."""
    env = jaxocc.make("curved_road")
    params = env.make_params(difficulty=5, max_steps=6)
    wrapped = LogWrapper(FlattenObservationWrapper(env))
    n, steps = 8, 14
    obs, state = jax.vmap(wrapped.reset, in_axes=(0, None))(jax.random.split(jax.random.PRNGKey(0), n), params)
    assert obs.shape == (n, 32 * 32 * 4)
    action = jnp.tile(jnp.array([12.0, 0.0]), (n, 1))

    def body(state, k):
        obs, state, reward, terminated, truncated, info = jax.vmap(wrapped.step, in_axes=(0, 0, 0, None))(
            jax.random.split(k, n), state, action, params)
        return state, (reward, terminated | truncated, info["returned_episode"], info["returned_episode_returns"])

    _, (reward, done, returned, returns) = jax.jit(lambda s: jax.lax.scan(
        body, s, jax.random.split(jax.random.PRNGKey(1), steps)))(state)
    reward, done, returned, returns = map(np.asarray, (reward, done, returned, returns))
    np.testing.assert_array_equal(done, returned)
    assert done.sum() >= n  # every env finished at least one episode (6-step limit)
    for b in range(n):
        start = 0
        for t in np.flatnonzero(done[:, b]):
            assert returns[t, b] == pytest.approx(reward[start:t + 1, b].sum(), rel=1e-5)
            start = t + 1


def test_pure_jax_rl_actor_critic_learns_the_cliff_walk():
    """A PureJaxRL-style loop written here (one-step actor-critic, tabular, vmapped envs, the
    whole training inside jit as a lax.scan over updates) on the gymnax-wrapped cliff walk."""
    env = LogWrapper(CliffWalk())
    params = CliffParams(slip=0.0, max_steps=40)
    n_envs, n_cells, lr, gamma = 32, 32, 0.5, 0.99

    def policy_logits(theta, obs):
        return obs @ theta["pi"]

    def update(carry, key):
        theta, obs, state = carry
        k_act, k_env = jax.random.split(key)
        action = jax.random.categorical(k_act, policy_logits(theta, obs))
        next_obs, state, reward, terminated, truncated, info = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
            jax.random.split(k_env, n_envs), state, action, params)
        bootstrap = info["final_observation"] @ theta["v"]
        target = reward + gamma * jnp.where(terminated, 0.0, bootstrap)
        advantage = target - obs @ theta["v"]

        def actor_loss(pi):
            logp = jax.nn.log_softmax(obs @ pi)[jnp.arange(n_envs), action]
            return -jnp.mean(jax.lax.stop_gradient(advantage) * logp)

        grads = {"pi": jax.grad(actor_loss)(theta["pi"]),
                 "v": -jnp.mean(advantage[:, None] * obs, axis=0)}
        theta = jax.tree.map(lambda p, g: p - lr * g, theta, grads)
        ended = info["returned_episode"]
        return (theta, next_obs, state), (jnp.sum(jnp.where(ended, info["returned_episode_returns"], 0.0)),
                                          jnp.sum(ended))

    @jax.jit
    def train(key):
        k_reset, k_train = jax.random.split(key)
        obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_reset, n_envs), params)
        theta = {"pi": jnp.zeros((n_cells, 4)), "v": jnp.zeros(n_cells)}
        (theta, _, _), (return_sum, ended) = jax.lax.scan(update, (theta, obs, state),
                                                          jax.random.split(k_train, 1500))
        return theta, return_sum, ended

    theta, return_sum, ended = jax.device_get(train(jax.random.PRNGKey(0)))
    first = return_sum[:200].sum() / max(ended[:200].sum(), 1)
    last = return_sum[-200:].sum() / max(ended[-200:].sum(), 1)
    assert last > first + 10  # it learned
    path = CliffWalk().greedy_path(lambda o: int(np.argmax(np.asarray(o) @ theta["pi"])), params)
    assert path[-1] == (params.rows - 1, params.cols - 1)  # the greedy policy reaches the goal
