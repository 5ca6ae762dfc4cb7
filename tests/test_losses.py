import math

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from jaxocc.agents import losses


def test_quantile_midpoints():
    np.testing.assert_allclose(losses.quantile_midpoints(3), [1 / 6, 1 / 2, 5 / 6], rtol=1e-6)
    with pytest.raises(ValueError, match="quantiles"):
        losses.quantile_midpoints(0)


@pytest.mark.parametrize(
    "pred, target, kappa, expected",
    [
        # N = 2, tau = (1/4, 3/4). u = (0.5, -0.5), inside kappa: 0.25 * 0.125 each.
        ([0.0, 1.0], [0.5], 1.0, 0.0625),
        # u = 3 > kappa: huber = 2.5; weights 1/4 and 3/4.
        ([0.0, 0.0], [3.0], 1.0, 2.5),
        # u = -2 < -kappa: huber = 1.5; weights |1/4 - 1| and |3/4 - 1|.
        ([0.0, 0.0], [-2.0], 1.0, 1.5),
        # N = 3, M = 2, kappa = 0.5: 1.75/6 + 0.4375 + 0.375 (worked out in the test's comments).
        ([0.0, 1.0, 2.0], [1.0, 3.0], 0.5, 1.75 / 6 + 0.4375 + 0.375),
        # kappa = 0, the plain quantile loss: tau = 1/2, |u| = 1 on both sides.
        ([0.0], [1.0, -1.0], 0.0, 0.5),
    ],
)
def test_quantile_huber_loss_by_hand(pred, target, kappa, expected):
    got = losses.quantile_huber_loss(jnp.array(pred), jnp.array(target), kappa)
    assert float(got) == pytest.approx(expected, rel=1e-5)


def test_quantile_huber_loss_stops_the_target_gradient():
    pred, target = jnp.array([0.0, 1.0]), jnp.array([0.5, 2.0])
    g_target = jax.grad(lambda t: losses.quantile_huber_loss(pred, t))(target)
    assert np.all(np.asarray(g_target) == 0.0)
    # d/dpred_1 at u = (0.5, 2.0) for tau = 1/4: -(1/4) * mean(0.5, 1.0) = -0.1875.
    g_pred = jax.grad(lambda p: losses.quantile_huber_loss(p, target))(pred)
    assert float(g_pred[0]) == pytest.approx(-0.1875)


def test_value_weights_by_hand():
    z = jnp.array([-20.0, -4.0, 0.0, 4.0])
    assert float(losses.distribution_value(z, "mean")) == pytest.approx(-5.0)
    assert float(losses.distribution_value(z, "q1")) == -20.0
    assert float(losses.distribution_value(z, "cvar:0.5")) == pytest.approx(-12.0)
    # alpha N = 1.2: the first quantile whole, a fifth of the second: (-20 - 0.8) / 1.2.
    assert float(losses.distribution_value(z, "cvar:0.3")) == pytest.approx(-20.8 / 1.2)
    assert float(losses.distribution_value(z, "cvar:1")) == pytest.approx(-5.0)
    assert float(losses.distribution_value(z, "quantile:3")) == 0.0
    for bad, match in (("median", "valid values"), ("cvar:0", "cvar level"), ("cvar:x", "cvar level"),
                       ("quantile:5", "quantile index"), ("quantile:0", "quantile index")):
        with pytest.raises(ValueError, match=match):
            losses.value_weights(bad, 4)


def test_quantile_regression_learns_a_known_distribution():
    """Reward 0 w.p. 0.9 and -20 w.p. 0.1, one state, one step: QR learns its quantiles."""
    n = 10
    opt = optax.adam(0.1)
    z = jnp.zeros(n)
    state = opt.init(z)

    @jax.jit
    def update(z, state, key):
        samples = jnp.where(jax.random.uniform(key, (512,)) < 0.1, -20.0, 0.0)
        grad = jax.grad(losses.quantile_huber_loss)(z, samples)
        step, state = opt.update(grad, state)
        return optax.apply_updates(z, step), state

    for key in jax.random.split(jax.random.PRNGKey(0), 3000):
        z, state = update(z, state, key)
    z = np.sort(np.asarray(z))
    # tau_1 = 0.05 < 0.1: the first quantile is the -20 atom; tau_2.. >= 0.15: the 0 atom.
    # With kappa = 1 each settles within kappa of its atom.
    assert z[0] == pytest.approx(-20.0, abs=1.0)
    np.testing.assert_allclose(z[1:], 0.0, atol=1.0)
    assert float(losses.distribution_value(jnp.asarray(z), "q1")) == pytest.approx(-20.0, abs=1.0)
    assert float(losses.distribution_value(jnp.asarray(z), "mean")) == pytest.approx(-2.0, abs=0.5)
    assert float(losses.distribution_value(jnp.asarray(z), "cvar:0.1")) == pytest.approx(-20.0, abs=1.0)
    assert float(losses.distribution_value(jnp.asarray(z), "cvar:0.2")) == pytest.approx(-10.0, abs=1.0)


def test_pi_and_tau_targets_differ_as_the_equations_say():
    # Two transitions, three actions, two quantiles at s'.
    next_z = jnp.array(
        [
            [[-10.0, 10.0], [1.0, 2.0], [0.5, 4.0]],  # q1 picks action 1 (1.0); the mean picks 2 (2.25)
            [[5.0, 6.0], [-1.0, 15.0], [2.0, 2.0]],  # q1 picks action 0 (5.0); the mean picks 1 (7.0)
        ]
    )
    action = jnp.array([0, 2])
    reward, gamma, terminated = jnp.array([1.0, 2.0]), 0.9, jnp.array([False, True])
    a_pi = losses.next_action(next_z, action, "q1", "pi")
    a_tau = losses.next_action(next_z, action, "q1", "tau")
    assert a_pi.tolist() == [1, 0] and a_tau.tolist() == [0, 2]
    assert losses.next_action(next_z, action, "mean", "pi").tolist() == [2, 1]
    pi = losses.td_target(reward, gamma, terminated, losses.gather_action(next_z, a_pi))
    tau = losses.td_target(reward, gamma, terminated, losses.gather_action(next_z, a_tau))
    # pi:  r + gamma Z(s', argmax_a' q1(s', a'));  tau: r + gamma Z(s', a). Terminal: r alone.
    np.testing.assert_allclose(pi, [[1 + 0.9 * 1.0, 1 + 0.9 * 2.0], [2.0, 2.0]], rtol=1e-6)
    np.testing.assert_allclose(tau, [[1 + 0.9 * -10.0, 1 + 0.9 * 10.0], [2.0, 2.0]], rtol=1e-6)
    with pytest.raises(ValueError, match="pi, tau"):
        losses.next_action(next_z, action, "q1", "policy")


def test_truncated_steps_bootstrap_and_terminal_steps_do_not():
    got = losses.td_target(jnp.array([1.0, 1.0]), 0.5, jnp.array([False, True]), jnp.array([4.0, 4.0]))
    assert got.tolist() == [3.0, 1.0]


def test_dqn_loss_by_hand():
    # TD errors 0.5 and -3: squared by default (0.125, 4.5); with kappa = 1 the -3 gives 2.5.
    q, target = jnp.array([1.0, 4.0]), jnp.array([1.5, 1.0])
    assert float(losses.dqn_loss(q, target)) == pytest.approx((0.125 + 4.5) / 2)
    assert float(losses.dqn_loss(q, target, kappa=1.0)) == pytest.approx((0.125 + 2.5) / 2)


def test_sac_losses_by_hand():
    log_pi, q = jnp.array([-1.0, -2.0]), jnp.array([3.0, 1.0])
    assert float(losses.sac_actor_loss(0.2, log_pi, q)) == pytest.approx((-3.2 - 1.4) / 2)
    log_alpha = jnp.log(0.2)
    loss = losses.sac_temperature_loss(log_alpha, log_pi, target_entropy=-2.0)
    assert float(loss) == pytest.approx(3.5 * math.log(0.2), rel=1e-5)
    # The entropy (1.5) is above the target (-2): the gradient lowers alpha.
    assert float(jax.grad(losses.sac_temperature_loss)(log_alpha, log_pi, -2.0)) == pytest.approx(3.5)
    soft = losses.soft_next_value(jnp.array([[1.0, 2.0]]), 0.5, jnp.array([-2.0]))
    assert soft.tolist() == [[2.0, 3.0]]
