"""The scene rules in real SUMO: pedestrians wait for a standing ego (held through TraCI, as the
JAX pedestrians wait), the curve's jam clears and its car drives off as in JAX, and only a
collision is terminal."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxocc.sim import actors
from sumo_bridge import SumoEnv


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    env = SumoEnv("pedestrian_crossing", difficulty=5, cache=tmp_path_factory.mktemp("nets"))
    yield env
    env.close()


def _standing(scene, s):
    return scene.replace(ego=scene.ego.replace(s=jnp.float32(s), l=jnp.float32(0.0), v=jnp.float32(0.0)))


def test_an_ego_standing_on_or_before_the_crosswalk_is_never_walked_into(crossing):
    lay = crossing.layout
    stops = np.linspace(lay.crosswalk.s - 6.0, lay.crosswalk.s + 2.0, 12)
    crossed = 0
    for seed, s in enumerate(stops):
        crossing.reset(seed=seed, scene=_standing(crossing.sample_scene(seed), s))
        for _ in range(int(crossing.params.max_steps)):
            _, _, term, trunc, info = crossing.step([0.0, 0.0])
            assert not info["collision"] and not info["sumo_collision"], f"walked into at s = {s:.1f}"
            if term or trunc:
                break
        t = crossing.traci
        crossed += sum(t.person.getPosition(p)[1] > lay.road.left_edge for p in t.person.getIDList())
    assert crossed > 0  # they still cross, in front of or behind it


def _one_pedestrian(env, seed, s_ego, v):
    lay = env.layout
    base = env.sample_scene(seed)
    peds = base.peds.replace(t0=jnp.asarray([0.0, 1e6, 1e6, 1e6], jnp.float32), speed=jnp.full((4,), 1.5, jnp.float32),
                             waypoints=base.peds.waypoints.at[0, 0, 0].set(lay.crosswalk.s - actors.FOOTWAY_CORNER - 1.0))
    return base.replace(peds=peds, ego=base.ego.replace(s=jnp.float32(s_ego), l=jnp.float32(0.0), v=jnp.float32(v)))


def test_a_held_pedestrian_crosses_once_the_ego_has_gone(crossing):
    lay = crossing.layout
    crossing.reset(seed=3, scene=_one_pedestrian(crossing, 3, lay.crosswalk.s, 0.0))
    t = crossing.traci
    for _ in range(12):  # standing on the crosswalk: the pedestrian reaches it and waits
        _, _, term, trunc, info = crossing.step([0.0, 0.0])
        assert not info["collision"]
    assert "ped0" in crossing._held
    waiting_at = t.person.getPosition("ped0")
    crossing.step([0.0, 0.0])
    assert np.allclose(t.person.getPosition("ped0"), waiting_at, atol=1e-6)
    for _ in range(12):  # the ego drives off; the pedestrian goes on across
        _, _, term, trunc, info = crossing.step([8.0, 0.0])
        assert not info["collision"]
        if term or trunc:
            break
    assert "ped0" not in crossing._held and t.person.getPosition("ped0")[1] > waiting_at[1] + 2.0


def test_the_jax_pedestrians_walk_sumo_s_paths(crossing):
    """With nobody in their way, each pedestrian enters the road when its SUMO twin does."""
    lay, t = crossing.layout, crossing.traci
    gaps = []
    for seed in range(8):
        scene = crossing.sample_scene(seed)
        scene = scene.replace(ego=scene.ego.replace(s=jnp.float32(250.0), v=jnp.float32(0.0)))
        crossing.reset(seed=seed, scene=scene)
        entered = {}
        for k in range(1, 251):  # 25 s of 0.1 s SUMO steps, the ego parked far down the road
            crossing.move_ego(scene.ego)
            t.simulationStep()
            for pid in t.person.getIDList():
                if pid not in entered and t.person.getPosition(pid)[1] > lay.road.right_edge:
                    entered[pid] = 0.1 * k
        peds = scene.peds
        legs = np.linalg.norm(np.diff(np.asarray(peds.waypoints), axis=1), axis=-1)
        for pid, t_sumo in entered.items():
            i = int(pid[3:])  # JAX: it reaches the road's edge at the end of its second leg
            t_jax = float(peds.t0[i]) + legs[i, :2].sum() / float(peds.speed[i])
            gaps.append(t_sumo - t_jax)
    gaps = np.asarray(gaps)
    assert len(gaps) >= 20
    assert abs(gaps.mean()) < 0.3 and np.median(np.abs(gaps)) < 0.3 and np.abs(gaps).max() < 1.5


def test_only_a_collision_ends_an_episode_as_terminal(crossing):
    scene = crossing.sample_scene(4)
    scene = scene.replace(peds=scene.peds.replace(t0=jnp.full((4,), 1e6, jnp.float32)),
                          ego=scene.ego.replace(s=jnp.float32(crossing.layout.road.length - 6.0)))
    crossing.reset(seed=4, scene=scene)
    _, r, term, trunc, info = crossing.step([10.0, 0.0])
    assert info["success"] and trunc and not term and r > 0


def test_the_jam_car_drives_off_as_in_jax(crossing, tmp_path):
    crossing.close()  # one SUMO per process
    env = SumoEnv("curved_road", difficulty=5, cache=tmp_path)
    try:
        lay = env.layout
        car = actors.Vehicle(s0=jnp.float32(60.0), clear_time=jnp.float32(3.0), present=jnp.array(True))
        scene = env.sample_scene(0).replace(vehicle=car)
        env.reset(seed=0, scene=scene)
        t = env.traci
        for k in range(1, 9):
            env.step([0.0, 0.0])  # the ego waits at the start
            (x, y), yaw = t.vehicle.getPosition("stopped"), 0.0
            s_front = float(jax.device_get(actors.road.world_to_frenet(x, y, yaw, lay)[0]))
            s_jax, v_jax = actors.vehicle_s(car, float(k), lay)
            assert s_front - 0.5 * lay.stopped_vehicle.length == pytest.approx(float(s_jax), abs=0.1)
            assert t.vehicle.getSpeed("stopped") == pytest.approx(float(v_jax), abs=1e-3)
    finally:
        env.close()
