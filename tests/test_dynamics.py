import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxocc.sim import dynamics
from jaxocc.sim.dynamics import DynamicsParams, EgoState

P = DynamicsParams()


def ego(v, l=0.0):
    f = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    return EgoState(s=f(0.0), l=f(l), v=f(v), heading=f(0.0))


def run(e, action, substeps):
    out = [e]
    for _ in range(substeps):
        out.append(dynamics.substep(out[-1], jnp.asarray(action, jnp.float32), P))
    return out


def test_one_substep_is_the_exact_exponential():
    # 10 -> 11 m/s: accel (1)(1 - e^-0.1) / 0.1 = 0.952 m/s^2 is inside the limits.
    new = dynamics.substep(ego(10.0), jnp.array([11.0, 0.0]), P)
    assert float(new.v) == pytest.approx(11.0 - math.exp(-0.1), abs=1e-5)
    assert float(new.s) == pytest.approx(0.1 * (10.0 + float(new.v)) / 2, abs=1e-5)


def test_trajectory_tends_to_v_f_and_l_f():
    traj = run(ego(5.0), [12.0, 1.0], 100)
    assert float(traj[-1].v) == pytest.approx(12.0, abs=0.05)
    assert float(traj[-1].l) == pytest.approx(1.0, abs=0.02)
    v = np.array([float(e.v) for e in traj])
    assert (np.diff(v) >= -1e-6).all()  # monotone approach


def test_speed_never_negative_and_braking_is_limited():
    traj = run(ego(10.0), [-6.0, 0.0], 30)
    v = np.array([float(e.v) for e in traj])
    assert (v >= 0).all()
    assert v[-1] == 0.0
    assert (np.diff(v) >= -P.brake_max * 0.1 - 1e-5).all()


def test_acceleration_is_limited():
    new = dynamics.substep(ego(0.0), jnp.array([20.0, 0.0]), P)
    assert float(new.v) == pytest.approx(P.accel_max * 0.1, abs=1e-6)


def test_no_lateral_motion_at_zero_speed():
    traj = run(ego(0.0), [0.0, 1.5], 20)
    assert all(float(e.l) == 0.0 for e in traj)
    assert all(float(e.s) == 0.0 for e in traj)


def test_lateral_rate_is_limited_by_speed():
    new = dynamics.substep(ego(2.0), jnp.array([2.0, 1.5]), P)
    # Unlimited the rate would be 1.5 (1 - e^-0.1) / 0.1 = 1.43 m/s; the limit is 0.3 * 2 = 0.6.
    assert float(new.l) == pytest.approx(0.06, abs=1e-6)
    assert float(new.heading) == pytest.approx(math.atan(0.3), abs=1e-5)


def test_actions_are_clipped_to_the_box():
    clipped = dynamics.clip_action(jnp.array([100.0, -10.0]), P)
    assert clipped.tolist() == [P.v_f_range[1], P.l_f_range[0]]


_substep = jax.jit(dynamics.substep)


@settings(max_examples=40, deadline=None)
@given(
    v0=st.floats(0.0, 25.0),
    actions=st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-50.0, 50.0)), min_size=1, max_size=30),
)
def test_any_clipped_action_sequence_keeps_speed_and_offset_in_range(v0, actions):
    e = ego(v0)
    for v_f, l_f in actions:
        e = _substep(e, dynamics.clip_action(jnp.array([v_f, l_f], jnp.float32), P), P)
        assert float(e.v) >= 0.0
        assert abs(float(e.l)) <= P.l_f_range[1] + 1e-5
        assert abs(float(e.heading)) <= math.atan(P.lateral_ratio) + 1e-5
