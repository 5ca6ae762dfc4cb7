import jax
import jax.numpy as jnp
import pytest

from jaxocc.sim import reward


@pytest.mark.parametrize(
    "v, a, l, collision, expected",
    [
        (5.0, 1.0, 0.5, False, 1 + 5 - 1 - 0.5),  # v < v_lim: r_m = v
        (10.0, 0.0, 0.0, False, 11.0),  # v = v_lim
        (12.0, -2.0, -1.0, False, 1 + (12 - 4) - 4 - 1),  # r_m = 12 - (12 - 10)^2 = 8
        (15.0, 0.0, 0.0, False, 1.0),  # r_m = max(0, 15 - 25) = 0
        (8.0, -3.0, 0.2, True, 0.0),  # collision
    ],
)
def test_reward_formula_by_hand(v, a, l, collision, expected):
    assert float(reward.reward(v, a, l, collision, 10.0)) == pytest.approx(expected)


def test_env_reward_matches_formula(crossing):
    params = crossing.make_params(difficulty=1)
    obs, state = crossing.reset(jax.random.PRNGKey(0), params)
    state = state.replace(ego=state.ego.replace(v=jnp.float32(9.5)))
    obs, state, r, done, info = crossing.step_env(None, state, jnp.array([13.0, 0.8]), params)
    v, a, l = float(info["speed"]), float(info["accel"]), float(info["lateral_offset"])
    assert v > 10.0  # above the limit: the quadratic branch
    expected = 1 + max(0.0, v - (v - 10.0) ** 2) - a * a - abs(l)
    assert float(r) == pytest.approx(expected, rel=1e-5)
