"""The smooth mode and the gradients of returns through the simulator (jaxocc.sim.smooth, jaxocc.evaluation.ablation)."""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxocc
from jaxocc import agents
from jaxocc.agents import planners
from jaxocc.evaluation import ablation
from jaxocc.sim import collision, geometry, observation

STEPS = 14
ACTIONS = jnp.tile(jnp.array([9.0, 0.0]), (STEPS, 1))
# Keys whose default scene has a pedestrian or the barrier close enough for non-zero gradients
# (at the crossing key 7: d return / d ped_speed about -400, survival 0.84; the pedestrians' walk
# of the crossing rule and variety left key 3's pedestrian out of the ego's way).
KEYS = {"pedestrian_crossing": 7, "curved_road": 0}
# m. On the curve the barrier is 1.35 m from the ego's side: at 0.1 m its collision probability
# per sub-step (~1e-6) changes below float32's resolution of the survival, so FD would read 0.
TEMPERATURES = {"pedestrian_crossing": 0.1, "curved_road": 0.3}


def _params(env, temperature, **kw):
    return env.make_params(difficulty=5, smooth=True, temperature=temperature, **kw)


def test_a_negative_temperature_is_refused():
    env = jaxocc.make("curved_road")
    with pytest.raises(ValueError, match="temperature must be >= 0"):
        env.make_params(smooth=True, temperature=-0.1)
    with pytest.raises(ValueError, match="only applies in the smooth mode"):
        env.make_params(smooth=False, temperature=0.1)
    assert env.make_params(temperature=0.1).smooth


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["pedestrian_crossing", "curved_road"])
def test_temperature_zero_is_the_hard_simulator_exactly(scene):
    env = jaxocc.make(scene)
    hard, soft = env.make_params(difficulty=5), _params(env, 0.0)
    actions = jnp.array([[9.0, 0.0], [12.0, 1.0], [6.0, -1.0], [10.0, 0.0]] * 4)

    def roll(params, key):
        obs, state = env.reset(key, params)

        def body(state, a):
            obs, state, r, d, info = env.step_env(None, state, a, params)
            return state, (obs, r, d, info["collision"])

        return obs, jax.lax.scan(body, state, actions)[1]

    collided = 0
    for k in range(4):
        key = jax.random.PRNGKey(k)
        (o0, (o, r, d, c)), (p0, (po, pr, pd, pc)) = jax.jit(roll)(hard, key), jax.jit(roll)(soft, key)
        np.testing.assert_array_equal(o0, p0)
        np.testing.assert_array_equal(o, po)
        np.testing.assert_array_equal(r, pr)
        np.testing.assert_array_equal(d, pd)
        np.testing.assert_array_equal(c, pc)
        collided += int(np.any(c))
    assert collided  # the comparison covers collisions


@pytest.mark.parametrize("scene", ["pedestrian_crossing", "curved_road"])
def test_smooth_returns_converge_to_the_hard_returns(scene):
    env = jaxocc.make(scene)
    hard = env.make_params(difficulty=5)
    f = jax.jit(lambda p, key: ablation.smooth_return(env, p, key, ACTIONS, STEPS))
    for k in range(3):
        key = jax.random.PRNGKey(k)
        r_hard, s_hard = f(hard, key)
        gaps = [abs(float(f(_params(env, t), key)[0] - r_hard)) for t in (0.3, 0.1, 0.03, 0.01)]
        assert all(b <= a + 1e-3 for a, b in zip(gaps, gaps[1:])), gaps
        assert gaps[-1] < 0.05, gaps
        assert float(f(_params(env, 0.01), key)[1]) == pytest.approx(float(s_hard), abs=1e-3)


def _central_difference(f, values, name, h):
    up, down = dict(values), dict(values)
    up[name], down[name] = values[name] + h, values[name] - h
    return (float(f(up)) - float(f(down))) / (2 * h)


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["pedestrian_crossing", "curved_road"])
def test_scene_parameter_gradients_match_finite_differences(scene):
    """d(smooth return)/d(each scene parameter) within 5% (+ 0.05 absolute) of central differences."""
    env = jaxocc.make(scene)
    params = _params(env, TEMPERATURES[scene])
    key = jax.random.PRNGKey(KEYS[scene])
    values = ablation.default_values(params)
    assert set(values) == set(ablation.names(scene))
    ret, surv, d_ret, d_surv = ablation.sensitivity(env, params, key, ACTIONS, STEPS)
    f = jax.jit(lambda v: ablation.smooth_return(env, ablation.with_values(params, v), key, ACTIONS, STEPS)[0])
    nonzero = 0
    for name in values:
        fd = _central_difference(f, values, name, 0.002 * max(1.0, abs(float(values[name]))))
        assert np.isfinite(float(d_ret[name])) and np.isfinite(float(d_surv[name]))
        assert float(d_ret[name]) == pytest.approx(fd, rel=0.05, abs=0.05), name
        nonzero += abs(fd) > 1.0
    assert nonzero >= 1


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["pedestrian_crossing", "curved_road"])
def test_policy_parameter_gradients_match_finite_differences(scene):
    """A SAC actor in the loop (network params, along a random direction) and the fixed planner's
    speed (a planner parameter): gradients of the smooth return against central differences."""
    env = jaxocc.make(scene)
    params = _params(env, TEMPERATURES[scene])
    key = jax.random.PRNGKey(KEYS[scene])
    sac = agents.make("cqr-sac-pi", env, params)
    state = sac.init(jax.random.PRNGKey(0), jnp.zeros((1,) + env.observation_space(params).shape))
    theta = sac.policy_params(state)
    leaves, tree = jax.tree.flatten(theta)
    direction = jax.tree.unflatten(tree, [jax.random.normal(jax.random.PRNGKey(i), x.shape) * 0.05
                                          for i, x in enumerate(leaves)])

    def ret_along(eps):
        th = jax.tree.map(lambda a, u: a + eps * u, theta, direction)
        return ablation.smooth_return(env, params, key, lambda obs: sac.act(th, obs[None])[0], STEPS)[0]

    f = jax.jit(ret_along)
    g = float(jax.jit(jax.grad(ret_along))(0.0))
    fd = (float(f(0.002)) - float(f(-0.002))) / 0.004
    assert np.isfinite(g) and g == pytest.approx(fd, rel=0.05, abs=0.05)

    base = planners.planner_params(env, params)

    def ret_speed(v):
        act = planners.make("fixed", params.grid, base.replace(speed_limit=v))
        return ablation.smooth_return(env, params, key, act, STEPS)[0]

    v0 = 0.9 * params.layout.road.speed_limit
    g = float(jax.jit(jax.grad(ret_speed))(v0))
    fd = (float(jax.jit(ret_speed)(v0 + 0.005)) - float(jax.jit(ret_speed)(v0 - 0.005))) / 0.01
    assert np.isfinite(g) and g == pytest.approx(fd, rel=0.05, abs=0.05)


@pytest.mark.slow
def test_gradients_are_finite_at_degenerate_points():
    """Zero distances and zero speeds: no NaN from sqrt, arctan2 or a division."""
    env = jaxocc.make("pedestrian_crossing")
    params = _params(env, 0.1)
    _, state = env.reset(jax.random.PRNGKey(0), params)

    def total(centres, v):
        ego = state.ego.replace(v=v, s=jnp.float32(0.0), l=jnp.float32(0.0))
        peds = state.peds.replace(waypoints=jnp.repeat(centres[:, None], state.peds.waypoints.shape[1], axis=1), t0=jnp.zeros(4))
        s = state.replace(ego=ego, peds=peds)
        return observation.perceive(s, params).sum() + collision.collision_probability(s, ego, 0.0, params)

    # A pedestrian at the LIDAR itself, one on a cell centre, one on the ego's edge, one far.
    centres = jnp.array([[0.0, 0.0], [0.75, 0.75], [2.25, 0.0], [40.0, -3.0]])
    g_c, g_v = jax.grad(total, argnums=(0, 1))(centres, jnp.float32(0.0))
    assert np.all(np.isfinite(g_c)) and np.isfinite(g_v)
    box = jnp.array([0.0, 0.0, 0.0, 2.25, 0.9])
    for point in ([0.0, 0.0], [2.25, 0.9], [2.25, 0.0]):
        g = jax.grad(lambda c: geometry.box_circle_gap(box, c, 0.3))(jnp.array(point))
        assert np.all(np.isfinite(g))
    obs_grad = jax.grad(lambda v: env.step_env(None, state.replace(ego=state.ego.replace(v=v)), jnp.array([0.0, 0.0]),
                                            params)[2])(jnp.float32(0.0))
    assert np.isfinite(obs_grad)


def test_projection_clips_into_the_valid_ranges_and_names_are_checked():
    out = ablation.project({"occluder_gap": jnp.float32(-1.0), "ped_speed": jnp.float32(9.0)})
    assert float(out["occluder_gap"]) == pytest.approx(0.3) and float(out["ped_speed"]) == 2.5
    with pytest.raises(ValueError, match="unknown scene parameter"):
        ablation.project({"wind": 1.0})
    params = jaxocc.make("curved_road").make_params(difficulty=5)
    with pytest.raises(ValueError, match="not a parameter of 'curved_road'"):
        ablation.with_values(params, {"ped_speed": 1.0})


def test_signed_gaps_agree_with_independent_overlap_tests():
    """The box-box separation is <= 0 exactly where one box's outline enters the other (dense
    samples), and the box-circle gap exactly where geometry's hard test says they overlap."""

    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(200):
        a = jnp.asarray([*rng.uniform(-3, 3, 2), rng.uniform(-3, 3), *rng.uniform(0.3, 2.5, 2)], jnp.float32)
        b = jnp.asarray([*rng.uniform(-3, 3, 2), rng.uniform(-3, 3), *rng.uniform(0.3, 2.5, 2)], jnp.float32)
        c, r = jnp.asarray(rng.uniform(-4, 4, 2), jnp.float32), jnp.float32(rng.uniform(0.1, 1.0))
        gap_bb, gap_bc = float(geometry.box_box_separation(a, b)), float(geometry.box_circle_gap(a, c, r))
        if abs(gap_bb) > 0.05:
            pa, pb = geometry.box_outline(a, 400), geometry.box_outline(b, 400)
            touching = (bool(jnp.any(geometry.box_point_distance(b, pa[:, 0], pa[:, 1]) <= 0))
                        or bool(jnp.any(geometry.box_point_distance(a, pb[:, 0], pb[:, 1]) <= 0)))
            assert (gap_bb <= 0) == touching
            assert (gap_bb <= 0) == bool(geometry.box_box_overlap(a, b))
            checked += 1
        if abs(gap_bc) > 1e-4:
            assert (gap_bc <= 0) == bool(geometry.box_circle_overlap(a, c, r))
    assert checked > 150
