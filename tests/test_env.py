import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import rollout

import jaxocc
from jaxocc.sim import road
from jaxocc.sim.ogm import FREE, OCCUPIED, UNKNOWN


def test_observation_channels(crossing):
    params = crossing.make_params(difficulty=5)
    obs, state = crossing.reset(jax.random.PRNGKey(0), params)
    assert obs.shape == (32, 32, 4) and obs.dtype == jnp.float32
    for _ in range(5):
        prev = state.ogm
        obs, state, *_ = crossing.step_env(None, state, jnp.array([8.0, 0.0]), params)
    obs = np.asarray(obs)
    assert set(np.unique(obs[..., :2])) <= {FREE, UNKNOWN, OCCUPIED}
    np.testing.assert_array_equal(obs[..., 0], np.asarray(state.ogm))
    np.testing.assert_array_equal(obs[..., 1], np.asarray(prev))
    assert set(np.unique(obs[..., 2])) <= {road.OFFROAD, road.SIDEWALK, road.CROSSWALK, road.ROAD}
    assert (obs[..., 2] == road.CROSSWALK).any()  # the crosswalk is 34 m ahead at t = 5 s
    np.testing.assert_allclose(obs[..., 3], float(state.ego.v) / params.speed_scale, rtol=1e-6)
    # The ego's own lane: the cells just ahead of it are road.
    assert (obs[20:27, 15:17, 2] == road.ROAD).all()


def test_same_key_same_trajectory(curved):
    params = curved.make_params(difficulty=3)
    actions = [jnp.array([12.0, 0.5 * np.sin(i)]) for i in range(12)]
    a = rollout(curved, params, jax.random.PRNGKey(7), actions)
    b = rollout(curved, params, jax.random.PRNGKey(7), actions)
    for x, y in zip(a["obs"], b["obs"]):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert [float(r) for r in a["reward"]] == [float(r) for r in b["reward"]]
    c = rollout(curved, params, jax.random.PRNGKey(8), actions)
    assert not all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(a["obs"], c["obs"]))


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["pedestrian_crossing", "curved_road"])
def test_jit_vmap_step_equals_python_loop(scene):
    env = jaxocc.make(scene)
    params = env.make_params(difficulty=4)
    n, steps = 6, 8
    keys = jax.random.split(jax.random.PRNGKey(1), n)
    rng = np.random.default_rng(0)
    actions = jnp.asarray(rng.uniform([-2, -1.5], [16, 1.5], size=(steps, n, 2)), jnp.float32)
    obs_b, state_b = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, params)
    step_b = jax.jit(jax.vmap(env.step_env, in_axes=(0, 0, 0, None)))
    batched = []
    for t in range(steps):
        obs_b, state_b, r_b, d_b, info_b = step_b(keys, state_b, actions[t], params)
        batched.append((obs_b, r_b, d_b, info_b["collision"]))
    # XLA may round differently in the batched program, so a surface sample lying exactly on a
    # cell or shadow boundary can flip: allow at most 2 of the 4096 values to differ.
    # The reference: one env at a time, each step a jitted unbatched step_env.
    reset, step = jax.jit(env.reset), jax.jit(env.step_env)
    for i in range(n):
        obs, state = reset(keys[i], params)
        for t in range(steps):
            obs, state, r, d, info = step(keys[i], state, actions[t, i], params)
            differ = np.abs(np.asarray(obs) - np.asarray(batched[t][0][i])) > 1e-5
            assert differ.sum() <= 2
            assert float(r) == pytest.approx(float(batched[t][1][i]), rel=1e-5, abs=1e-5)
            assert bool(d) == bool(batched[t][2][i])
            assert bool(info["collision"]) == bool(batched[t][3][i])


def test_difficulty_changes_without_recompiling(crossing):
    reset = jax.jit(crossing.reset)
    boxes = []
    for d in (1, 3, 5):
        _, state = reset(jax.random.PRNGKey(0), crossing.make_params(difficulty=d))
        boxes.append(np.asarray(state.boxes[0]))
    assert reset._cache_size() == 1
    assert boxes[0][1] < boxes[2][1]  # the occluder moves towards the road


def test_time_limit_and_road_end_truncate_only_a_collision_terminates(curved):
    params = curved.make_params(difficulty=1, max_steps=6)
    _, state = curved.reset(jax.random.PRNGKey(0), params)
    for t in range(6):
        _, state, _, terminated, info = curved.step_env(None, state, jnp.array([-6.0, 0.0]), params)
        assert not bool(terminated) and bool(info["truncated"]) == (t == 5)
        assert bool(curved.is_truncated(state, params)) == (t == 5)
    assert bool(info["truncated"]) and not bool(info["terminated"]) and not bool(info["collision"])
    # No stopped vehicle: driving on reaches the end of the road, a success and a truncation (the
    # drive goes on beyond the scene; a learner bootstraps there).
    params = curved.make_params(difficulty=1, max_steps=100)
    _, state = curved.reset(jax.random.PRNGKey(0), params)
    state = state.replace(vehicle=state.vehicle.replace(present=jnp.array(False)))
    for _ in range(100):
        _, state, _, terminated, info = curved.step_env(None, state, jnp.array([15.0, 0.0]), params)
        assert not bool(terminated)
        if info["truncated"]:
            break
    assert bool(info["success"]) and bool(info["truncated"]) and not bool(info["terminated"])
    assert float(info["progress"]) >= params.layout.road.length


def test_info_fields(crossing):
    params = crossing.make_params(difficulty=2)
    _, state = crossing.reset(jax.random.PRNGKey(0), params)
    _, new, _, _, info = crossing.step_env(None, state, jnp.array([9.0, 0.4]), params)
    for name in ("speed", "accel", "lateral_offset", "collision", "success", "difficulty", "terminated", "truncated"):
        assert name in info
    assert float(info["speed"]) == float(new.ego.v)
    assert float(info["accel"]) == pytest.approx(float(new.ego.v - state.ego.v), abs=1e-5)
    assert float(info["lateral_offset"]) == float(new.ego.l)
    assert int(info["difficulty"]) == 2


def test_out_of_range_actions_are_clipped(crossing):
    params = crossing.make_params()
    _, state = crossing.reset(jax.random.PRNGKey(0), params)
    hi = jnp.array([params.dynamics.v_f_range[1], params.dynamics.l_f_range[1]])
    a = crossing.step_env(None, state, jnp.array([1e3, 50.0]), params)
    b = crossing.step_env(None, state, hi, params)
    np.testing.assert_array_equal(np.asarray(a[0]), np.asarray(b[0]))
    assert float(a[2]) == float(b[2])


def test_nan_action_holds_the_state_and_is_flagged(crossing):
    params = crossing.make_params()
    _, state = crossing.reset(jax.random.PRNGKey(0), params)
    obs, new, r, done, info = jax.jit(crossing.step_env)(None, state, jnp.array([jnp.nan, 0.0]), params)
    assert bool(info["invalid_action"])
    assert float(new.ego.v) == pytest.approx(float(state.ego.v), abs=1e-4)
    assert float(new.ego.l) == 0.0
    leaves = jax.tree.leaves((obs, new, r))
    assert all(np.isfinite(np.asarray(x, np.float64)).all() for x in leaves)


def test_nan_action_raises_in_checked_mode():
    env = jaxocc.make("pedestrian_crossing", checked=True)
    params = env.make_params()
    _, state = env.reset(jax.random.PRNGKey(0), params)
    with pytest.raises(Exception, match="NaN or inf"):
        jax.block_until_ready(jax.jit(env.step_env)(None, state, jnp.array([jnp.nan, 0.0]), params))
    states = jax.tree.map(lambda x: jnp.stack([x, x]), state)
    bad = jnp.array([[8.0, 0.0], [8.0, jnp.inf]])
    with pytest.raises(Exception, match="NaN or inf"):
        jax.block_until_ready(jax.vmap(env.step_env, in_axes=(None, 0, 0, None))(None, states, bad, params))
    # A finite action passes.
    env.step_env(None, state, jnp.array([8.0, 0.0]), params)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="unknown scene 'highway'.*curved_road.*pedestrian_crossing"):
        jaxocc.make("highway")
    env = jaxocc.make("curved_road")
    for d in (0, 6, 2.5, -1):
        with pytest.raises(ValueError, match="difficulty"):
            env.make_params(difficulty=d)
    with pytest.raises(ValueError, match="max_steps"):
        env.make_params(max_steps=0)
    other = jaxocc.make("pedestrian_crossing").make_params()
    with pytest.raises(ValueError, match="params are for scene 'pedestrian_crossing'"):
        env.reset(jax.random.PRNGKey(0), other)


def test_step_auto_resets_with_final_observation_and_keeps_flags_apart(curved):
    params = curved.make_params(difficulty=1, max_steps=3)
    key = jax.random.PRNGKey(5)
    obs, state = curved.reset(key, params)
    step = jax.jit(curved.step)
    for t in range(3):
        plain = curved.step_env(key, state, jnp.array([0.0, 0.0]), params)
        obs, state, r, terminated, truncated, info = step(key, state, jnp.array([0.0, 0.0]), params)
        # jit and eager code may round the speed differently in the last bit.
        np.testing.assert_allclose(np.asarray(info["final_observation"]), np.asarray(plain[0]), atol=1e-5)
    assert bool(truncated) and not bool(terminated)
    assert bool(info["truncated"]) and not bool(info["terminated"])
    assert int(state.t) == 0  # a new episode
    fresh_obs, fresh = curved.reset(jax.random.fold_in(key, 1), params)
    np.testing.assert_allclose(np.asarray(obs), np.asarray(fresh_obs), atol=1e-5)
    assert float(state.ego.v) == pytest.approx(float(fresh.ego.v), abs=1e-5)
    assert not np.array_equal(np.asarray(obs), np.asarray(info["final_observation"]))


@pytest.mark.slow
def test_stepwise_is_the_jitted_rollout_to_the_bit_and_shares_one_env_program(curved):
    """rollout.stepwise (the env compiled once, policies on their own) gives a jitted rollout's log
    exactly, auto-resets included, and a second env of the same scene reuses its program."""
    from jaxocc.sim import rollout

    params = curved.make_params(difficulty=5, max_steps=6)
    keys = jax.random.split(jax.random.PRNGKey(3), 4)

    def act(obs, k):  # a policy that reads the observation and its key
        return jnp.stack([obs[:, 20, 16, 3] * 10.0 + jax.random.uniform(k, (obs.shape[0],)), jnp.zeros(obs.shape[0])], -1)

    record = rollout.fields("speed", "collision")
    want = jax.jit(lambda k, kk: rollout.rollout(curved, params, act, k, kk, 9, record))(keys, jax.random.PRNGKey(5))
    got = rollout.stepwise(curved, params, act, keys, jax.random.PRNGKey(5), 9, record)
    assert bool(np.asarray(want[1]["done"]).any())  # the auto-reset is exercised
    for w, g in zip(jax.tree.leaves(want), jax.tree.leaves(got)):
        np.testing.assert_array_equal(np.asarray(w), np.asarray(g))
    assert jaxocc.make("curved_road") == curved and hash(jaxocc.make("curved_road")) == hash(curved)
    before = rollout.batched.cache_info().hits
    rollout.stepwise(jaxocc.make("curved_road"), curved.make_params(difficulty=5, max_steps=6), act, keys,
                     jax.random.PRNGKey(6), 2, record)
    assert rollout.batched.cache_info().hits == before + 1
