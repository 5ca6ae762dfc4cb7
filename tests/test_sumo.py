"""The SUMO harness, in real SUMO through libsumo: networks, SumoEnv against the JAX env, the
Gymnasium adapter, worker evaluation with resume and a killed worker, and bad input."""
from __future__ import annotations

import json
import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import sumolib
from gymnasium.utils.env_checker import check_env

import sumo_bridge.gymnasium_env  # noqa: F401  (registers the ids)
from jaxocc.sim import actors, observation, road
from jaxocc.sim.scenes import SCENES
from jaxocc.sim.state import ego_box
from sumo_bridge import binaries, evaluation, network
from sumo_bridge.env import EGO, SumoEnv

ROOT = pathlib.Path(__file__).resolve().parents[1]

SCENE_NAMES = ("pedestrian_crossing", "curved_road")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("sumo-nets")


class OneAtATime:
    """SumoEnvs by scene, at most one open (one SUMO per process)."""

    def __init__(self, cache):
        self.cache, self.envs = cache, {}

    def __call__(self, scene) -> SumoEnv:
        if scene not in self.envs:
            for env in self.envs.values():
                env.close()
            self.envs = {scene: SumoEnv(scene, difficulty=5, cache=self.cache)}
        return self.envs[scene]

    def close(self):
        for env in self.envs.values():
            env.close()


@pytest.fixture(scope="module")
def sumo_env(cache):
    envs = OneAtATime(cache)
    yield envs
    envs.close()


def _without_comments(path) -> str:
    return re.sub(r"<!--.*?-->", "", open(path).read(), flags=re.S)


# ------------------------------------------------------------------------- networks
@pytest.mark.parametrize("scene", SCENE_NAMES)
def test_network_is_deterministic_and_matches_the_layout(scene, tmp_path):
    layout = SCENES[scene]
    a = network.build(layout, 5, tmp_path / "a")
    b = network.build(layout, 5, tmp_path / "b")
    assert _without_comments(a.net_file) == _without_comments(b.net_file)
    assert open(a.additional_file).read() == open(b.additional_file).read()
    net = sumolib.net.readNet(a.net_file, withInternal=True, withPedestrianConnections=True)
    # The ego lane's centre line is the jaxocc reference line: l = 0 along it.
    lane = net.getLane(f"{a.ego_edges[0]}_{a.ego_lane}")
    xy = np.asarray(lane.getShape())
    assert np.abs(np.asarray(road.lateral_offset(xy[:, 0], xy[:, 1], layout))).max() < 0.01
    assert lane.getWidth() == pytest.approx(layout.road.lane_width)
    if layout.crosswalk is not None:
        crossing = [e for e in net.getEdges(withInternal=True) if e.getFunction() == "crossing"]
        assert len(crossing) == 1
        shape = np.asarray(crossing[0].getLanes()[0].getShape())
        assert shape[:, 0].mean() == pytest.approx(layout.crosswalk.s, abs=0.05)
        assert crossing[0].getLanes()[0].getWidth() == pytest.approx(layout.crosswalk.width)
        # It spans the whole carriageway.
        assert shape[:, 1].min() <= layout.road.right_edge + 0.05 and shape[:, 1].max() >= layout.road.left_edge - 0.05


def test_every_difficulty_builds_and_moves_the_occluder_and_barrier(tmp_path):
    spaces = [network.build(SCENES["pedestrian_crossing"], d, tmp_path).occluder_space for d in range(1, 6)]
    ys = [s[1] for s in spaces]
    assert ys == sorted(ys) and len(set(ys)) == 5  # the gap shrinks with the difficulty
    for d in range(1, 6):
        net = network.build(SCENES["curved_road"], d, tmp_path)
        text = open(net.additional_file).read()
        assert 'id="barrier"' in text


# ------------------------------------------------------------------------- SumoEnv vs JAX
def _jax_rollout(env, params, key, actions):
    obs, state = env.reset(key, params)
    out = [(obs, state, None)]
    for a in actions:
        obs, state, r, d, info = env.step_env(None, state, jnp.asarray(a), params)
        out.append((obs, state, info))
        if bool(d):
            break
    return out


@pytest.mark.slow
@pytest.mark.parametrize("scene", SCENE_NAMES)
def test_open_loop_ego_trajectory_matches_jax(scene, sumo_env):
    """The same action sequence: SUMO's reported ego pose within 1 cm of the JAX ego, every step."""
    env = sumo_env(scene)
    actions = [(9.0, 0.0), (10.0, 1.0), (6.0, 1.0), (12.0, -1.0), (4.0, 0.0), (10.0, 0.5)]
    key = jax.random.PRNGKey(7)
    jax_steps = _jax_rollout(env.jax_env, env.params, key, actions)
    env.reset(seed=7, key=key)
    for a, (_, jstate, jinfo) in zip(actions, jax_steps[1:]):
        _, r, term, trunc, info = env.step(np.asarray(a))
        sumo_box = env._vehicle_box(EGO)
        jax_box = np.asarray(ego_box(jstate.ego, env.params))
        assert np.abs(sumo_box[:2] - jax_box[:2]).max() < 0.01
        assert abs((sumo_box[2] - jax_box[2] + np.pi) % (2 * np.pi) - np.pi) < 1e-3
        assert info["speed"] == pytest.approx(float(jinfo["speed"]), abs=1e-4)
        if term or trunc:
            break


@pytest.mark.slow
@pytest.mark.parametrize("scene", SCENE_NAMES)
def test_frozen_scene_ogms_agree(scene, sumo_env):
    """The JAX env's own scene, with its pedestrians frozen at the poses SUMO reports, gives
    the OGM SumoEnv observes on at least 95% of cells, at every step of an open-loop drive."""
    env = sumo_env(scene)
    actions = [(8.0, 0.0)] * 3 + [(6.0, 0.8)] * 3 + [(8.0, 0.0)] * 6
    for seed in (3, 4):
        key = jax.random.PRNGKey(seed)
        obs, _ = env.reset(seed=seed, key=key)
        jobs, jstate = env.jax_env.reset(key, env.params)
        agreements = [float((obs[..., 0] == np.asarray(jobs[..., 0])).mean())]
        for a in actions:
            obs, _, term, trunc, _ = env.step(np.asarray(a))
            _, jstate, _, done, _ = env.jax_env.step_env(None, jstate, jnp.asarray(a), env.params)
            if term or trunc or bool(done):
                break
            frozen = jstate.replace(peds=env._state.peds, t=jnp.zeros((), jnp.int32))
            jax_ogm = np.asarray(observation.perceive(frozen, env.params))
            agreements.append(float((obs[..., 0] == jax_ogm).mean()))
            assert (obs[..., 2] == np.asarray(observation.road_channel(frozen, env.params))).mean() >= 0.95
        assert min(agreements) >= 0.95, agreements
        assert len(agreements) >= 4  # the first frames and at least three steps


@pytest.mark.slow
def test_pedestrian_on_the_crossing_path_hits_a_fixed_speed_ego(sumo_env):
    """One pedestrian timed to be on the crosswalk when a 9 m/s ego arrives: our footprint
    check says collision, on the crosswalk, and so does SUMO's own report wherever the pedestrian's
    centre is inside the ego's width (a graze of the ego's corner SUMO's geometry may miss)."""
    env = sumo_env("pedestrian_crossing")
    lay = env.layout
    base = env.sample_scene(0)
    v = 9.0
    hits, square = [], 0
    for t0 in np.arange(2.0, 8.01, 1.0):
        peds = base.peds.replace(
            t0=jnp.asarray([t0, 1e6, 1e6, 1e6], jnp.float32),
            speed=jnp.full((4,), 1.5, jnp.float32),
            waypoints=base.peds.waypoints.at[0, 0, 0].set(lay.crosswalk.s - actors.FOOTWAY_CORNER - 1.0))
        scene = base.replace(peds=peds, ego=base.ego.replace(v=jnp.float32(v)))
        env.reset(seed=1, scene=scene)
        for _ in range(int(env.params.max_steps)):
            _, _, term, trunc, info = env.step(np.array([v, 0.0]))
            if term or trunc:
                break
        if info["collision"]:
            hits.append(t0)
            s = info["progress"]
            assert abs(s - lay.crosswalk.s) < 0.5 * lay.crosswalk.width + lay.ego.length
            ped_l = env.traci.person.getPosition("ped0")[1]
            if abs(ped_l - info["lateral_offset"]) < 0.5 * lay.ego.width:
                square += 1
                assert info["sumo_collision"], "SUMO's own collision report missed the pedestrian"
        else:
            assert trunc and not term  # the time limit (or the road's end) ends a safe drive
    assert square, "no pedestrian timing hit the fixed-speed ego squarely"
    assert len(hits) < 7  # and early or late pedestrians are missed


@pytest.mark.slow
@pytest.mark.parametrize("scene", SCENE_NAMES)
def test_scene_generation_is_deterministic_for_a_seed(scene, sumo_env):
    env = sumo_env(scene)
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=11)
        trace = [obs]
        for _ in range(8):
            obs, r, term, trunc, info = env.step(np.array([7.0, 0.3]))
            trace.append(obs)
            if term or trunc:
                break
        runs.append(np.stack(trace))
    np.testing.assert_array_equal(runs[0], runs[1])
    other, _ = env.reset(seed=12)
    assert not np.array_equal(other, runs[0][0])


@pytest.mark.slow
def test_bad_actions_and_misuse(sumo_env):
    env = sumo_env("curved_road")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="2 finite numbers"):
        env.step(np.array([1.0, 2.0, 3.0]))
    with pytest.raises(RuntimeError, match="one SUMO instance runs per process"):
        SumoEnv("pedestrian_crossing", cache=env.network.net_file.rsplit("/", 2)[0]).reset(seed=0)


def test_unknown_scene_lists_the_valid_ones():
    with pytest.raises(ValueError, match="valid scenes: curved_road, pedestrian_crossing"):
        SumoEnv("roundabout")


def test_missing_sumo_binaries_say_how_to_install(monkeypatch):
    monkeypatch.delenv("SUMO_HOME", raising=False)
    monkeypatch.setenv("PATH", "/nonexistent")
    monkeypatch.setitem(sys.modules, "sumo", None)  # as if the eclipse-sumo wheel were not installed
    with pytest.raises(binaries.SumoNotFoundError, match="pip install eclipse-sumo"):
        binaries.binary("netconvert")


# ------------------------------------------------------------------------- Gymnasium
@pytest.mark.slow
def test_gymnasium_check_env_passes(sumo_env):
    sumo_env.close()
    sumo_env.envs = {}
    env = gymnasium.make("jaxocc/SumoPedestrianCrossing-v0", difficulty=5)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, _ = env.reset(seed=3)
        assert env.observation_space.contains(obs)
    finally:
        env.close()


# ------------------------------------------------------------------------- evaluation
def _episodes(n, name="fixed", scene="curved_road"):
    return [evaluation.Episode(name, name, scene, 5, 0, i) for i in range(n)]


def test_each_worker_keeps_to_its_policies_so_fewer_compile_each():
    # Three policies of three episodes, two workers freed in turn: the first two policies go to one
    # worker each, the last is shared once the others run dry (4 compilations, where handing out
    # the episodes in order made each worker compile all three: 6).
    eps = [ep for name in ("aware", "naive", "fixed") for ep in _episodes(3, name)]
    todo = evaluation.by_policy(eps)
    last, given = {}, []
    while todo:
        worker = len(given) % 2
        ep, tries = evaluation.next_episode(todo, last, worker)
        last[worker] = evaluation.policy_key(ep)
        given.append((worker, ep.name, ep.episode))
    assert [g for g in given if g[0] == 0] == [(0, "aware", 0), (0, "aware", 1), (0, "aware", 2), (0, "fixed", 0),
                                               (0, "fixed", 2)]
    assert [g for g in given if g[0] == 1] == [(1, "naive", 0), (1, "naive", 1), (1, "naive", 2), (1, "fixed", 1)]
    assert len({(w, name) for w, name, _ in given}) == 4
    assert sorted((name, i) for _, name, i in given) == sorted((ep.name, ep.episode) for ep in eps)


@pytest.mark.slow
def test_a_killed_worker_is_replaced_and_every_episode_counted_once(tmp_path, cache):
    out = tmp_path / "episodes.jsonl"
    killed = []

    def kill_one(rec, pool):
        if not killed and pool.busy_pids():
            pid = pool.busy_pids()[0]
            os.kill(pid, signal.SIGKILL)  # SUMO runs in this worker process (libsumo)
            killed.append(pid)

    records = evaluation.run(_episodes(6), out, workers=2, cache=cache, on_record=kill_one)
    assert killed
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert sorted(r["episode"] for r in lines) == list(range(6))
    assert [r["episode"] for r in records] == list(range(6))
    # The rerun episode is the same as a clean run of it.
    again = evaluation.run(_episodes(6), tmp_path / "clean.jsonl", workers=1, cache=cache)
    assert [r["rewards"] for r in again] == [r["rewards"] for r in records]


@pytest.mark.slow
def test_an_interrupted_evaluation_resumes_without_redoing_or_losing_episodes(tmp_path, cache):
    out = tmp_path / "episodes.jsonl"

    class Stop(Exception):
        pass

    def stop_after_two(rec, pool, seen=[]):
        seen.append(rec)
        if len(seen) == 2:
            raise Stop

    with pytest.raises(Stop):
        evaluation.run(_episodes(5, "aware"), out, workers=1, cache=cache, on_record=stop_after_two)
    assert len(out.read_text().splitlines()) == 2
    with out.open("a") as f:
        f.write('{"name": "aware", "torn')  # a writer killed mid-line
    records = evaluation.run(_episodes(5, "aware"), out, workers=1, cache=cache)
    keys = [evaluation.record_key(r) for r in evaluation.read_records(out)]
    assert len(keys) == len(set(keys)) == 5
    assert [r["episode"] for r in records] == list(range(5))


@pytest.mark.slow
def test_sumo_and_jax_episodes_of_the_aware_planner_agree_on_the_curve(cache, tmp_path):
    """No pedestrians on the curve: SUMO and JAX see the same static scene, so the aware
    planner's episodes match (outcomes exactly, speeds to 1e-3)."""
    eps = _episodes(4, "aware")
    sumo = evaluation.run(eps, tmp_path / "e.jsonl", workers=1, cache=cache)
    jax_recs = evaluation.jax_episodes(eps)
    for a, b in zip(sumo, jax_recs):
        assert (a["collision"], a["success"], a["length"]) == (b["collision"], b["success"], b["length"])
        np.testing.assert_allclose(a["speeds"], b["speeds"], atol=1e-3)
        assert len(a["offsets"]) == len(b["offsets"]) == a["length"]  # the ego's lateral offsets, m
        np.testing.assert_allclose(a["offsets"], b["offsets"], atol=1e-3)
        assert a["sumo_collision"] == a["collision"]


def _eval_sumo(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "benchmarks.eval_sumo", *args], capture_output=True, text=True,
                          cwd=cwd)


def test_eval_sumo_rejects_unknown_agents_and_scenes():
    done = _eval_sumo("--agents", "ppo")
    assert done.returncode == 2 and "valid agents: fixed, naive, aware, sac" in done.stderr
    done = _eval_sumo("--scenes", "roundabout")
    assert done.returncode == 2 and "valid scenes: curved_road, pedestrian_crossing" in done.stderr


@pytest.mark.slow
def test_eval_sumo_rejects_a_corrupt_or_mismatched_checkpoint(tmp_path):
    junk = tmp_path / "junk.msgpack"
    junk.write_bytes(b"\x00not a policy")
    done = _eval_sumo("--policy", f"x={junk}", "--scenes", "curved_road")
    assert done.returncode == 2 and "not a readable jaxocc policy" in done.stderr
    shipped = "checkpoints/pedestrian_crossing/dqn/seed0/policy-seed0.msgpack"
    done = _eval_sumo("--policy", f"x={shipped}", "--scenes", "curved_road")
    assert done.returncode == 2 and "trained on 'pedestrian_crossing'" in done.stderr
    for names in (("qr-dqn",), ("x", "x")):  # a name taken by an agent, or given twice
        done = _eval_sumo("--policy", *[f"{n}={shipped}" for n in names], "--scenes", "pedestrian_crossing")
        assert done.returncode == 2 and "is taken" in done.stderr


@pytest.mark.slow
def test_eval_sumo_cli_writes_the_table_and_resumes(tmp_path):
    args = ("--agents", "fixed", "aware", "--scenes", "curved_road", "--episodes", "3", "--workers", "1",
            "--out", str(tmp_path), "--no-progress")
    first = _eval_sumo(*args)
    assert first.returncode == 0, first.stderr
    table = json.loads((tmp_path / "table1_sumo.json").read_text())["table"]["curved_road"]
    assert set(table) == {"fixed", "aware"}
    for row in table.values():
        assert row["seeds"] == [] and len(row["per_seed"]) == 1
        assert row["per_seed"][0]["episodes"] == 3
        assert set(row["per_seed"][0]["gap"]) == {"r_bar", "collision_pct", "v_bar", "a5"}
        assert row["summary"]["sumo"] == row["per_seed"][0]["sumo"]  # one run: its own summary
    assert "| fixed |" in first.stdout and " / " in first.stdout
    second = _eval_sumo(*args)
    assert second.returncode == 0 and "6 reused, 0 to run" in second.stdout  # --out names the same run
    assert len((tmp_path / "episodes.jsonl").read_text().splitlines()) == 6


@pytest.mark.slow
def test_eval_sumo_summarises_an_agent_over_its_training_seeds(tmp_path):
    """Two real qr-dqn policy files as seeds 0 and 1 (the shipped seeds 0 and 1):
    each is run on the same scenes, and the row's summary is their mean with a bootstrap interval."""
    ck = tmp_path / "ck"
    for seed, source in ((0, ROOT / "checkpoints/curved_road/qr-dqn/seed0"),
                         (1, ROOT / "checkpoints/curved_road/qr-dqn/seed1")):
        (ck / "curved_road" / "qr-dqn" / f"seed{seed}").mkdir(parents=True)
        shutil.copy(source / "policy-seed0.msgpack", ck / "curved_road" / "qr-dqn" / f"seed{seed}")
    done = _eval_sumo("--agents", "qr-dqn", "--seeds", "all", "--scenes", "curved_road", "--episodes", "4",
                      "--workers", "1", "--checkpoints", str(ck), "--out", str(tmp_path / "out"), "--no-progress")
    assert done.returncode == 0, done.stderr
    row = json.loads((tmp_path / "out" / "table1_sumo.json").read_text())["table"]["curved_road"]["qr-dqn"]
    assert row["seeds"] == [0, 1] and [p["seed"] for p in row["per_seed"]] == [0, 1]
    for side in ("sumo", "jax"):
        values = [p[side]["v_bar"] for p in row["per_seed"]]
        assert row["summary"][side]["v_bar"] == pytest.approx(np.mean(values))
        lo, hi = row["summary"][side]["v_bar_seeds_ci95"]
        assert min(values) - 1e-9 <= lo <= hi <= max(values) + 1e-9
    records = [json.loads(line) for line in (tmp_path / "out" / "episodes.jsonl").read_text().splitlines()]
    assert sorted((r["policy"].split("/")[-2], r["episode"]) for r in records) == [
        (f"seed{k}", i) for k in (0, 1) for i in range(4)]
    assert "| qr-dqn | 0,1 |" in done.stdout
    # a retrained seed (another file at the same path) is run again, not resumed from the old one
    shutil.copy(ck / "curved_road/qr-dqn/seed0/policy-seed0.msgpack", ck / "curved_road/qr-dqn/seed1")
    again = _eval_sumo("--agents", "qr-dqn", "--seeds", "all", "--scenes", "curved_road", "--episodes", "4",
                       "--workers", "1", "--checkpoints", str(ck), "--out", str(tmp_path / "out"), "--no-progress")
    assert again.returncode == 0 and "4 reused, 4 to run" in again.stdout
    missing = _eval_sumo("--agents", "qr-dqn", "--seeds", "7", "--scenes", "curved_road", "--checkpoints", str(ck),
                         "--out", str(tmp_path / "out"))
    assert missing.returncode == 2 and "shipped seeds: [0, 1]" in missing.stderr
    bad = _eval_sumo("--seeds", "first", "--out", str(tmp_path / "out"))
    assert bad.returncode == 2 and "--seeds takes 'all' or training seeds" in bad.stderr


def test_jaxocc_world_to_frenet_inverts_frenet_to_world():
    for layout in SCENES.values():
        s, l, h = jnp.array([3.0, 70.0, 140.0]), jnp.array([-1.0, 0.5, 2.0]), jnp.array([0.1, -0.2, 0.0])
        x, y, yaw = road.frenet_to_world(s, l, layout)
        s2, l2, h2 = road.world_to_frenet(x, y, yaw + h, layout)
        np.testing.assert_allclose(np.stack([s2, l2, h2]), np.stack([s, l, h]), atol=1e-4)

