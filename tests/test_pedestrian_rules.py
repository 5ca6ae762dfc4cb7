"""SUMO's crossing rules in the JAX walk (`actors.crossing_blocked`, `actors.entry_blocked`,
`actors.walk`'s `crossing_vehicle`) on hand-worked cases and against real SUMO, and the pedestrians' variety for
training (`actors.vary_pedestrians`, `EnvParams.ped_start_jitter` / `ped_stripe_prob`)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxocc.sim import actors
from jaxocc.sim.env import make
from jaxocc.sim.scenes import PEDESTRIAN_CROSSING
from jaxocc.sim.state import TRAINING_VARIETY

LAY = PEDESTRIAN_CROSSING  # crosswalk at s = 75, 4 m wide: its junction starts at 71.95 m
FAR = jnp.array([-500.0, 0.0, 0.0, 2.25, 0.9])  # the vehicle box of the old rule, out of the way
STRIPE = 75.0 + actors.CROSSING_STRIPE  # 76.04 m
CORNER = (73.5, -7.69)
ENTRY = 3.5 + float(np.hypot(STRIPE - CORNER[0], LAY.road.right_edge - CORNER[1]))  # walked at the road's edge


def _ped(walked, speed=1.5):
    wp = jnp.array([[[70.0, -7.69], list(CORNER), [STRIPE, LAY.road.right_edge], [STRIPE, 8.25]]])
    return actors.Pedestrians(waypoints=wp, t0=jnp.zeros(1), speed=jnp.full(1, speed),
                              walked=jnp.full(1, walked, jnp.float32))


def _after(walked, front, v, speed=1.5):
    """Distance walked after one 0.1 s sub-step with a vehicle of front `front` (m), 4.5 m long, at v."""
    peds = actors.walk(_ped(walked, speed), 0.0, 0.1, FAR, LAY, crossing_vehicle=(front, front - 4.5, v))
    return float(peds.walked[0])


def test_the_hand_worked_thresholds():
    on_road = ENTRY + 1.0
    # 10 m/s: braking front 72 + 100 / 9 is far past the stripe; on the junction at 72 > 71.95.
    assert _after(on_road, 72.0, 10.0) == pytest.approx(on_road)
    assert _after(on_road, 71.9, 10.0) == pytest.approx(on_road + 0.15)  # not yet on the junction
    # 2 m/s: braking front 75.3 + 4 / 9 = 75.74 < 76.04 - 0.25; 75.4 + 4 / 9 = 75.84 > 75.79.
    assert _after(on_road, 75.3, 2.0) == pytest.approx(on_road + 0.15)
    assert _after(on_road, 75.4, 2.0) == pytest.approx(on_road)
    # Released once the rear has passed the stripe's near side (76.04 - 0.3 = 75.74).
    assert _after(on_road, 75.7 + 4.5, 10.0) == pytest.approx(on_road)
    assert _after(on_road, 75.8 + 4.5, 10.0) == pytest.approx(on_road + 0.15)


def test_where_a_held_pedestrian_stands():
    # Before the road it walks up to the road's edge, not past it.
    assert _after(ENTRY - 0.05, 72.0, 10.0) == pytest.approx(ENTRY)
    assert _after(ENTRY - 1.0, 72.0, 10.0) == pytest.approx(ENTRY - 0.85)  # on the sidewalk: walks on
    # Past the ego lane (3.5 m of the crossing) it walks on; in it, it stands.
    lane = LAY.road.lane_width
    assert _after(ENTRY + lane + 0.1, 72.0, 10.0) == pytest.approx(ENTRY + lane + 0.25)
    assert _after(ENTRY + lane - 0.1, 72.0, 10.0) == pytest.approx(ENTRY + lane - 0.1)
    # Without the crossing vehicle, the old rule alone: it walks on.
    peds = actors.walk(_ped(ENTRY + 1.0), 0.0, 0.1, FAR, LAY)
    assert float(peds.walked[0]) == pytest.approx(ENTRY + 1.15)


def test_a_pedestrian_waiting_at_the_edge_goes_only_once_the_braking_front_is_1_m_short():
    # Front 74.6 m at 3.2 m/s: braking front 74.6 + 3.2^2 / 9 = 75.74 m, short of 76.04 - 0.25 =
    # 75.79 (an arriving pedestrian walks on; the entry rule needs a front past 75.125), past 76.04
    # - 1.0 = 75.04 (one already waiting at the edge waits on).
    assert _after(ENTRY - 0.05, 74.6, 3.2) == pytest.approx(ENTRY + 0.10)
    assert _after(ENTRY, 74.6, 3.2) == pytest.approx(ENTRY)
    # Front 74.0 m at 3 m/s: 74.0 + 1.0 = 75.0 < 75.04, so the waiting one goes too.
    assert _after(ENTRY, 74.0, 3.0) == pytest.approx(ENTRY + 0.15)
    # Not yet on the junction (front 71.9 m): no rule holds it, however fast the vehicle.
    assert _after(ENTRY, 71.9, 10.0) == pytest.approx(ENTRY + 0.15)


def test_a_slow_or_standing_vehicle_near_the_stripe_keeps_a_pedestrian_off_the_road():
    # Standing, front 75.15 > 76.04 - 0.915 = 75.125 (on the junction, rear 70.65 before 75.74): it
    # waits at the road's edge, also once it stands exactly there; front 75.10 it walks on.
    assert _after(ENTRY - 0.05, 75.15, 0.0) == pytest.approx(ENTRY)
    assert _after(ENTRY, 75.15, 0.0) == pytest.approx(ENTRY)
    assert _after(ENTRY - 0.05, 75.10, 0.0) == pytest.approx(ENTRY + 0.10)
    # At 0.5 m/s the braking front 75.15 + 0.25 / 9 is short of 75.79 (crossing_blocked does not
    # hold), this rule does; one already on the road is left to the other rules (it walks on).
    assert _after(ENTRY - 0.05, 75.15, 0.5) == pytest.approx(ENTRY)
    assert _after(ENTRY + 1.0, 75.15, 0.5) == pytest.approx(ENTRY + 1.15)
    # Released once the rear has passed the stripe's near side (75.74).
    assert _after(ENTRY - 0.05, 75.70 + 4.5, 0.0) == pytest.approx(ENTRY)
    assert _after(ENTRY - 0.05, 75.80 + 4.5, 0.0) == pytest.approx(ENTRY + 0.10)


def _footway(starts, t0, speeds):
    n = len(starts)
    wp = jnp.array([[[x, -7.69], list(CORNER), [STRIPE, LAY.road.right_edge], [STRIPE, 8.25]] for x in starts])
    return actors.Pedestrians(waypoints=wp, t0=jnp.array(t0, jnp.float32), speed=jnp.array(speeds, jnp.float32),
                              walked=jnp.zeros(n))


def test_a_fast_pedestrian_that_catches_a_slow_one_soon_after_it_appears_is_held_up():
    # Fast one from 67 m at t0 = 0, 2 m/s; slow one from 70 m at t0 = 1 s, 1 m/s: 67 + 2t = 70 + (t - 1)
    # at t = 2 s, at 71 m (before the slow one's corner, 73.5 m, at t = 4.5 s), 1 s after both are there.
    start, hold = actors.footway_holdups(_footway([67.0, 70.0], [0.0, 1.0], [2.0, 1.0]))
    assert float(start[0]) == pytest.approx(2.0) and float(hold[0]) == pytest.approx(actors.HOLDUP_TIME)
    assert float(hold[1]) == 0.0  # the slow one is never held
    # Both there from t = 0, the catch at t = 6 s (60 + 2t = 66 + t, at 72 m): seen coming, passed.
    assert float(actors.footway_holdups(_footway([60.0, 66.0], [0.0, 0.0], [2.0, 1.0]))[1][0]) == 0.0
    # A catch after the slow one's corner (66 + 2t = 70 + t at t = 4 s, its corner at 3.5 s): none.
    assert float(actors.footway_holdups(_footway([66.0, 70.0], [0.0, 0.0], [2.0, 1.0]))[1][0]) == 0.0
    # The held one crosses a stripe nearer the crosswalk's centre line, the other where it was.
    aside = actors.step_aside(_footway([67.0, 70.0], [0.0, 1.0], [2.0, 1.0]))
    np.testing.assert_allclose(np.asarray(aside.waypoints[:, 2:, 0]),
                               [[STRIPE - actors.STRIPE_WIDTH] * 2, [STRIPE] * 2], atol=1e-5)
    # The walk: held from t = 2 s for HOLDUP_TIME, so by t = 3 s it has walked 2 (3 - HOLDUP_TIME) m.
    peds = _footway([67.0, 70.0], [0.0, 1.0], [2.0, 1.0])
    for k in range(30):
        peds = actors.walk(peds, 0.1 * k, 0.1 * (k + 1), FAR, LAY)
    assert float(peds.walked[0]) == pytest.approx(2.0 * (3.0 - actors.HOLDUP_TIME), abs=1e-4)
    assert float(peds.walked[1]) == pytest.approx(2.0, abs=1e-4)


def test_the_hold_up_has_the_walk_s_gradient():
    # The slow one appears at 1.07 s, caught at t = 1.93 s, held to 2.63 s (both inside sub-steps).
    # By t = 3 s the fast one has walked v0 (3 - HOLDUP_TIME) (its hold over): d/dv0 = 3 -
    # HOLDUP_TIME, d/dv1 = 0 (where it was caught moves, not how long it stood).
    def walked_at_3(speeds):
        peds = _footway([67.0, 70.0], [0.0, 1.07], [2.0, 1.0]).replace(speed=speeds)
        for k in range(30):
            peds = actors.walk(peds, 0.1 * k, 0.1 * (k + 1), FAR, LAY)
        return peds.walked[0]

    grad = np.asarray(jax.grad(walked_at_3)(jnp.array([2.0, 1.0])))
    np.testing.assert_allclose(grad, [3.0 - actors.HOLDUP_TIME, 0.0], atol=1e-4)


def test_the_env_holds_a_pedestrian_on_the_crossing_while_the_ego_drives_through():
    env = make("pedestrian_crossing")
    params = env.make_params(difficulty=5)
    state = env.initial_state(jax.random.PRNGKey(0), params)
    peds = _ped(ENTRY + 1.0).replace(waypoints=jnp.repeat(_ped(0.0).waypoints, 4, axis=0), t0=jnp.zeros(4),
                                     speed=jnp.full(4, 1.5), walked=jnp.full(4, ENTRY + 1.0))
    # The ego's front 5.5 m before the junction at 10 m/s: 1 m per sub-step, it is on the junction
    # (front 72.45 m) at the start of sub-step 6, so the pedestrian walks sub-steps 0..5 only.
    ego = state.ego.replace(s=jnp.float32(71.95 - 2.25 - 5.5), v=jnp.float32(10.0))
    state = state.replace(peds=peds, ego=ego)
    new = jax.jit(env.step_env)(jax.random.PRNGKey(1), state, jnp.array([10.0, 0.0]), params)[1]
    walked = float(new.peds.walked[0]) - (ENTRY + 1.0)
    assert walked == pytest.approx(6 * 0.15, abs=1e-4)


def test_the_variety_is_off_by_default_and_bit_for_bit_the_old_scene():
    env = make("pedestrian_crossing")
    keys = jax.random.split(jax.random.PRNGKey(2), 64)
    plain = jax.vmap(lambda k: env.initial_state(k, env.make_params(difficulty=5)))(keys)
    # The scene's own draw, with those held up on the footway a stripe nearer (`step_aside`).
    peds = jax.vmap(lambda k: actors.step_aside(actors.sample_pedestrians(jax.random.split(k, 3)[1], LAY, 5)))(keys)
    np.testing.assert_array_equal(np.asarray(plain.peds.t0), np.asarray(peds.t0))
    np.testing.assert_array_equal(np.asarray(plain.peds.waypoints), np.asarray(peds.waypoints))


@pytest.mark.slow
def test_the_training_params_vary_the_pedestrians_within_the_measured_range():
    env = make("pedestrian_crossing")
    keys = jax.random.split(jax.random.PRNGKey(3), 500)
    plain = jax.vmap(lambda k: env.initial_state(k, env.make_params(difficulty=5)))(keys).peds
    varied = jax.vmap(lambda k: env.initial_state(k, env.training_params(difficulty=5)))(keys).peds
    lo, hi = TRAINING_VARIETY["ped_start_jitter"]
    dt = np.asarray(varied.t0 - plain.t0)
    moved = np.asarray(plain.t0) > -lo  # not clipped at t0 = 0
    assert (dt[moved] >= lo - 1e-5).all() and (dt <= hi + 1e-5).all()
    assert dt[moved].mean() == pytest.approx(0.5 * (lo + hi), abs=0.03)
    # The variety's own stripe shift: each scene's waypoints less its `step_aside` (held up by the
    # pedestrians' own t0, so the jitter can change who is held up).
    def aside(peds):
        held = np.asarray(jax.vmap(actors.footway_holdups)(peds)[1]) > 0
        return np.where(held, -actors.STRIPE_WIDTH, 0.0)[..., None]

    shift = ((np.asarray(varied.waypoints[..., 2:, 0]) - aside(varied))
             - (np.asarray(plain.waypoints[..., 2:, 0]) - aside(plain)))
    np.testing.assert_allclose(np.unique(np.round(shift, 4)), [-actors.STRIPE_WIDTH, 0.0], atol=1e-4)
    assert (shift[..., 0] == shift[..., 1]).all()  # the entry and the far end move together
    assert (shift[..., 0] != 0).mean() == pytest.approx(TRAINING_VARIETY["ped_stripe_prob"], abs=0.04)
    np.testing.assert_array_equal(np.asarray(varied.speed), np.asarray(plain.speed))
    assert make("curved_road").training_params().ped_stripe_prob == 0.0  # no pedestrians there


@pytest.mark.parametrize("field, value", [("ped_start_jitter", (0.5, 0.1)), ("ped_start_jitter", (-3.0, 0.0)),
                                          ("ped_start_jitter", 0.3), ("ped_stripe_prob", 1.5),
                                          ("ped_stripe_prob", float("nan"))])
def test_bad_variety_is_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        make("pedestrian_crossing").make_params(**{field: value})


@pytest.mark.parametrize("speeds, least", [((4, 5, 6), 0.97), ((0, 1, 2), 0.9)], ids=["6-10 m/s", "2-4 m/s"])
def test_the_crossing_rule_follows_sumo_s_persons(speeds, least):
    """Real SUMO: a lone person on the crossing and the ego at 6, 8 and 10 m/s (or 2, 3 and 4),
    timed so that it is on the junction while the person crosses: SUMO's person stands, and the
    JAX person stays within 0.3 m of it on nearly every sub-step (without the rule: 47-76%; at 2-4
    m/s these trials agree on 92.5% of sub-steps, on 67.7% with the braking front's first fit,
    0.40 m past the stripe)."""
    from benchmarks import pedestrians

    trials = [7 * j + i for j in (17, 20, 23, 26) for i in speeds]  # pedestrians.SPEEDS[i]
    rows = pedestrians.measure_vehicle(trials, log=lambda *_: None)
    stood = [r for r in rows if not r["moved"] and not r["held_by_harness"]]
    assert len(stood) > 30  # SUMO's own rule held the person (not the harness's)
    agree = np.mean([abs(r["jax_l"] - r["sumo_l"]) < 0.3 for r in rows])
    before = np.mean([abs(r["jax_l_without_rule"] - r["sumo_l"]) < 0.3 for r in rows])
    assert agree >= least and before < 0.9, (agree, before)


def test_a_standing_ego_keeps_sumo_s_person_off_the_road_as_the_jax_one():
    """Real SUMO: the ego standing with its front at 74.5-76 m and a lone person walking to the
    crossing: SUMO's person crosses in front of a front at or before 75.10 m and waits at the
    road's edge for one at 75.15 m or more; the JAX person does the same (`entry_blocked`)."""
    from benchmarks import pedestrians

    rows = pedestrians.measure_standing([74.5, 75.1, 75.15, 75.5, 76.0], trials=(0, 7), log=lambda *_: None)
    assert len(rows) == 10
    for r in rows:
        crosses = r["front"] <= 75.1
        assert (r["sumo_max_l"] > 8.0) == crosses and (r["jax_max_l"] > 8.0) == crosses, r
        if not crosses:
            assert r["sumo_max_l"] == pytest.approx(LAY.road.right_edge, abs=0.1)
            assert r["jax_max_l"] == pytest.approx(LAY.road.right_edge, abs=0.1)


@pytest.mark.slow
def test_a_person_waiting_for_a_braking_ego_waits_in_sumo_and_by_the_jax_rules():
    """Real SUMO: a lone person reaching the road's edge while the ego brakes to a stop at the
    crossing (benchmarks.pedestrians part 4, its ego started 2.2-1.8 m short): SUMO's person
    waits at the edge while the braking front is 0.25-1 m short of its stripe, where the JAX
    rule without the release margin let it go (20 of 64 sub-steps measured), and the rules with
    it agree with SUMO's wait or go on nearly every sub-step (61 of 64)."""
    from benchmarks import pedestrians

    rows = pedestrians.measure_braking(offsets=(-2.2, -2.0, -1.8), log=lambda *_: None)
    assert len(rows) > 40
    waits_jax_goes = sum((not r["went"]) and not r["jax_waits"] for r in rows)
    waits_jax_went_without = sum((not r["went"]) and not r["jax_waits_without_release_margin"] for r in rows)
    agree = np.mean([r["jax_waits"] != r["went"] for r in rows])
    assert waits_jax_goes <= 1 and waits_jax_went_without >= 10 and agree >= 0.9, (waits_jax_goes, waits_jax_went_without, agree)


@pytest.mark.slow
def test_the_footway_hold_ups_follow_sumo_s_persons():
    """Real SUMO: 80 random crossing scenes with no vehicle in the persons' way (part 1 of
    benchmarks.pedestrians): the persons the JAX walk holds up on the footway reach the road about
    when SUMO's do, and SUMO's are late against the free walk (no hold-up, no step aside), so the
    rule is needed (2026-12-21, 200 scenes: +0.05 s from the JAX walk, +0.62 s from the free walk)."""
    from benchmarks import pedestrians

    rows = pedestrians.measure(80, seed=0, log=lambda *_: None)
    held = [r for r in rows if r["holdup"] and r.get("enter_gap") is not None]
    assert len(held) >= 8
    with_rule = np.mean([r["enter_gap"] for r in held])
    free_walk = np.mean([r["enter_gap_free_walk"] for r in held])
    assert abs(with_rule) < 0.25 and free_walk > 0.4, (with_rule, free_walk)
    others = [r["enter_gap_free_walk"] for r in rows if not r["holdup"] and r.get("enter_gap_free_walk") is not None]
    assert abs(np.mean(others)) < 0.15  # the free walk is the JAX walk of everyone else


def test_the_measurement_reads_a_track_by_hand():
    """benchmarks.pedestrians.crossings: a person at 1 m/s along x = 76.04 from l = -4 (NaN for
    the first 5 sub-steps, before it appears) enters the road (l = -1.75) at t = 0.5 + 2.25 s and
    leaves it (l = 5.25) 7 s later."""
    from benchmarks import pedestrians

    t = 0.1 * (np.arange(150) + 1)
    track = np.stack([np.full(150, STRIPE), -4.0 + np.clip(t - 0.6, 0.0, None)], axis=1)
    track[:5] = np.nan
    out = pedestrians.crossings(track, LAY, 0.1)
    assert out["enter"] == pytest.approx(0.5 + 0.1 + 2.25, abs=1e-6)
    assert out["leave"] - out["enter"] == pytest.approx(7.0, abs=1e-6)
    assert out["cross_s"] == pytest.approx(STRIPE)
    rows = [{"others": 0, "crossing_offset": 0.0, "enter_gap": 0.1}, {"others": 2, "crossing_offset": -0.64,
                                                                       "enter_gap": 0.5}]
    summary = pedestrians.summarise(rows)
    assert summary["with others"]["crossing_stripes"] == {"-1": 1} and summary["alone"]["crossing_stripes"] == {"0": 1}
    assert summary["all"]["enter_gap"]["mean"] == pytest.approx(0.3)
