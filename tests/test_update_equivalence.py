"""The cheaper update computes the same function (issue 27): `networks.sort_quantiles` and
`networks.patches` against the forms they replaced (`jnp.sort`; 9 strided slices of the padded
input, differentiated by autodiff), values and gradients; a few updates of each family from one
init on one fixed batch sequence, old forms against new; the shipped policies' outputs."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxocc import agents
from jaxocc.agents import dqn, losses, networks, policies

UPDATES = 3
BATCH = 8
OBS = (32, 32, 4)  # the driving scenes' observation


def reference_patches(x):
    """The patches as the encoder cut them before issue 27: 9 strided slices, concatenated."""
    h, w = x.shape[-3], x.shape[-2]
    padded = jnp.pad(x, [(0, 0)] * (x.ndim - 3) + [(1, 1), (1, 1), (0, 0)])
    return jnp.concatenate([padded[..., i:i + h:2, j:j + w:2, :] for i in range(3) for j in range(3)], axis=-1)


def reference_sort(z):
    return jnp.sort(z, axis=-1)


class ReferenceDQN(dqn.DQN):
    """The DQN loss before issue 27: every action's quantiles sorted, then the taken action's."""

    def loss(self, params, target_params, batch):
        cfg = self.cfg
        z = losses.gather_action(self.net.apply(params, batch["obs"]), batch["action"])
        next_z = self.net.apply(target_params, batch["next_obs"])
        a_next = losses.next_action(next_z, batch["action"], cfg.value, cfg.target)
        target = losses.td_target(batch["reward"], cfg.gamma, batch["terminated"], losses.gather_action(next_z, a_next))
        return jnp.mean(jax.vmap(losses.quantile_huber_loss, in_axes=(0, 0, None))(z, target, cfg.kappa))


def use_old_forms(monkeypatch):
    """From here to the test's end, the networks trace with the replaced forms."""
    monkeypatch.setattr(networks, "patches", reference_patches)
    monkeypatch.setattr(networks, "sort_quantiles", reference_sort)
    monkeypatch.setattr(dqn, "sort_quantiles", reference_sort)


def value_and_grad(f, x, w):
    """f(x) and the gradient of sum(f(x) * w), compiled."""
    return jax.jit(lambda x: (f(x), jax.grad(lambda x: jnp.sum(f(x) * w))(x)))(x)


@pytest.mark.parametrize("shape", [(2, 3, 5, 6, 3), pytest.param((3, 16, 16, 16), marks=pytest.mark.slow),
                                   pytest.param((2, 3, 8, 8, 32), marks=pytest.mark.slow)])
def test_patches_match_the_strided_slices_and_their_gradient(shape):
    x = jax.random.normal(jax.random.PRNGKey(0), shape)
    w = jax.random.normal(jax.random.PRNGKey(1), reference_patches(x).shape)
    value, grad = value_and_grad(networks.patches, x, w)
    ref_value, ref_grad = value_and_grad(reference_patches, x, w)
    np.testing.assert_array_equal(value, ref_value)
    np.testing.assert_allclose(grad, ref_grad, rtol=1e-6, atol=1e-6)  # the same terms, summed in another order


def test_sort_quantiles_matches_jnp_sort_with_ties():
    z = jax.random.normal(jax.random.PRNGKey(0), (4, 18, 32))
    ties = jnp.round(z * 2) / 2  # many equal values: the stable order decides where each gradient goes
    w = jax.random.normal(jax.random.PRNGKey(1), z.shape)
    for v in (z, ties, jnp.zeros_like(z)):
        for got, want in zip(value_and_grad(networks.sort_quantiles, v, w), value_and_grad(reference_sort, v, w)):
            np.testing.assert_array_equal(got, want)


def batches(key, action):
    """UPDATES fixed batches of BATCH transitions; `action(key, n)` draws the stored actions."""
    out = []
    for k in jax.random.split(key, UPDATES):
        k_obs, k_next, k_a, k_r, k_t = jax.random.split(k, 5)
        out.append({"obs": jax.random.uniform(k_obs, (BATCH,) + OBS),
                    "next_obs": jax.random.uniform(k_next, (BATCH,) + OBS), "action": action(k_a, BATCH), "reward": jax.random.normal(k_r, (BATCH,)),
                    "terminated": jax.random.uniform(k_t, (BATCH,)) < 0.2})
    return out


def train(agent, seq):
    """The losses and the final state of UPDATES updates on the batch sequence, from one init."""
    update = jax.jit(agent.update)
    state = agent.init(jax.random.PRNGKey(3), seq[0]["obs"][:1])
    loss = []
    for i, batch in enumerate(seq):
        state, l = update(state, batch, jax.random.PRNGKey(100 + i))
        loss.append(float(l))
    return np.array(loss), state


def assert_same_learning(old, new):
    (old_loss, old_state), (new_loss, new_state) = old, new
    np.testing.assert_allclose(new_loss, old_loss, rtol=1e-5)
    for a, b in zip(jax.tree.leaves(old_state), jax.tree.leaves(new_state)):
        np.testing.assert_allclose(b, a, rtol=1e-4, atol=1e-6)


@pytest.mark.slow  # about 30 s here: two compiles of the DQN update
@pytest.mark.parametrize("name", ["qr-dqn", "cqr-dqn-pi"])
def test_dqn_family_learns_the_same(name, monkeypatch):
    cfg = agents.config(name, features=64)
    seq = batches(jax.random.PRNGKey(0), lambda k, n: jax.random.randint(k, (n,), 0, 18))
    new = train(dqn.DQN(cfg, 18), seq)
    use_old_forms(monkeypatch)
    assert_same_learning(train(ReferenceDQN(cfg, 18), seq), new)


@pytest.mark.slow  # about a minute here: two compiles of the SAC update
def test_sac_family_learns_the_same(monkeypatch):
    agent = agents.from_table("qr-sac", agents.config("qr-sac", features=64), {"low": [-1.0, -1.0], "high": [1.0, 1.0]})
    seq = batches(jax.random.PRNGKey(0), lambda k, n: jax.random.uniform(k, (n, 2), minval=-1.0, maxval=1.0))
    new = train(agent, seq)
    use_old_forms(monkeypatch)
    assert_same_learning(train(agent, seq), new)


@pytest.mark.parametrize("name", ["qr-dqn", "qr-sac", pytest.param("cqr-dqn-pi", marks=pytest.mark.slow)])
def test_shipped_policies_act_the_same(name, monkeypatch):
    """The values of every action (DQN) or the actor's mean and log std (SAC): the policy's
    action is a function of them (the greedy action; the tanh of the mean)."""
    policy = policies.load(f"checkpoints/pedestrian_crossing/{name}/seed0/policy-seed0.msgpack")
    obs = jax.random.uniform(jax.random.PRNGKey(0), (64,) + OBS)
    if agents.family(name) == "dqn":
        outputs = lambda: policy.model.values(policy.params, obs)  # noqa: E731
    else:
        outputs = lambda: policy.model.actor.apply(policy.params, obs)  # noqa: E731
    new = jax.jit(outputs)()
    use_old_forms(monkeypatch)
    old = jax.jit(outputs)()
    for a, b in zip(jax.tree.leaves(old), jax.tree.leaves(new)):
        np.testing.assert_allclose(b, a, rtol=1e-5, atol=1e-5)
    if agents.family(name) == "dqn":
        np.testing.assert_array_equal(np.argmax(new, axis=-1), np.argmax(old, axis=-1))
