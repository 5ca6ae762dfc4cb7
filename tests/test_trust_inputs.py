"""Issue 28's bad input (items 4, 5, 6, 8, 9): each is refused through the public interface, a
CLI's exit 2 with a one-line message or the API's exception naming what is wrong, before any
work, and leaving nothing behind."""
import argparse
import dataclasses
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import refused
from flax import serialization

import jaxocc
from jaxocc import agents
from jaxocc.agents import policies, registry
from jaxocc.evaluation import demo, evaluate
from jaxocc.sim.dynamics import DynamicsParams
from jaxocc.sim.ogm import GridParams
from jaxocc.training import checkpoints, cli, loop, run
from jaxocc.training.config import RunConfig

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "checkpoints/pedestrian_crossing/dqn/seed0/policy-seed0.msgpack"


# ------------------------------------------------------------------ 4: NaN or inf in a policy or checkpoint
def _policy_with(tmp_path, change) -> pathlib.Path:
    payload = serialization.msgpack_restore(SHIPPED.read_bytes())
    payload = jax.tree.map(lambda x: np.array(x) if isinstance(x, np.ndarray) else x, payload)  # writable
    change(payload)
    path = tmp_path / "broken.msgpack"
    path.write_bytes(serialization.msgpack_serialize(payload))
    return path


def _first_kernel(payload):
    layer = next(iter(payload["params"]["params"].values()))
    return layer["kernel"] if "kernel" in layer else next(iter(layer.values()))["kernel"]


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_policy_with_non_finite_weights_is_refused_where_it_is_loaded(tmp_path, capsys, bad):
    path = _policy_with(tmp_path, lambda p: _first_kernel(p).__setitem__((0, 0), bad))
    with pytest.raises(policies.PolicyFileError, match="holds NaN or inf in params/params/.*/kernel: .*retrain it"):
        policies.load(path)
    err = refused(evaluate.main, ["--policy", str(path), "--steps", "64"], capsys)
    assert str(path) in err and "NaN or inf" in err


def test_a_policy_with_a_nan_action_table_is_refused(tmp_path, capsys):
    path = _policy_with(tmp_path, lambda p: p["table"]["actions"].__setitem__((3, 0), np.nan))
    err = refused(evaluate.main, ["--policy", str(path), "--steps", "64"], capsys)
    assert "holds NaN or inf in table/actions" in err


def test_a_checkpoint_holding_nan_is_refused_on_resume(tmp_path, capsys):
    settings = (("buffer_size", 64),)  # a small replay buffer: a small file
    cfg = RunConfig(agent="dqn", settings=settings)
    template = run.Run(cfg).template()
    leaves, treedef = jax.tree.flatten(template)
    arrays = [np.zeros(x.shape, x.dtype) for x in leaves]
    first_param = jax.tree.leaves(template.agent.params)[0]
    i = next(k for k, x in enumerate(leaves) if x is first_param)
    arrays[i].flat[0] = np.nan
    out = tmp_path / "run"
    checkpoints.save_checkpoint(out / "checkpoint.msgpack", cfg, jax.tree.unflatten(treedef, arrays), 1)
    err = refused(cli.main, ["--agent", "dqn", "--set", "buffer_size=64", "--out", str(out), "--resume",
                             "--no-progress"], capsys)
    assert f"holds NaN or inf in array {i} (the train state's .agent.params" in err and "restore a good copy" in err


# ------------------------------------------------------------------ 5: every --set setting range-checked
BAD_SETTINGS = [
    ("dqn", "lr=-0.01", "lr must be a finite number in (0, 1], got -0.01"),
    ("dqn", "lr=nan", "lr must be a finite number in (0, 1], got nan"),
    ("sac", "lr=inf", "lr must be a finite number in (0, 1], got inf"),
    ("dqn", "eps_start=7", "eps_start must be a finite number in [0, 1], got 7.0"),
    ("dqn", "eps_end=-3", "eps_end must be a finite number in [0, 1], got -3.0"),
    ("dqn", "eps_end=0.5", "eps_end 0.5 is above eps_start 0.1"),  # with eps_start=0.1
    ("dqn", "num_envs=0", "num_envs must be an int >= 1, got 0"),
    ("dqn", "batch_size=0", "batch_size must be an int >= 1, got 0"),
    ("dqn", "buffer_size=32", "batch_size 64 is larger than the buffer (buffer_size 32)"),
    ("dqn", "learning_starts=-1", "learning_starts must be an int >= 0, got -1"),
    ("dqn", "updates_per_step=0", "updates_per_step must be an int >= 1, got 0"),
    ("dqn", "obs_quantum=nan", "obs_quantum must be a finite number in [0, 1], got nan"),
    ("dqn", "curriculum_period=-5", "curriculum_period must be an int >= 0, got -5"),
    ("qr-dqn", "n_quantiles=0", "n_quantiles must be an int >= 1, got 0"),
    ("dqn", "gamma=0", "gamma must be a finite number in (0, 1], got 0.0"),
    ("sac", "gamma=1.5", "gamma must be a finite number in (0, 1], got 1.5"),
    ("dqn", "kappa=-1", "kappa must be a finite number >= 0, got -1.0"),
    ("dqn", "target_period=0", "target_period must be an int >= 1, got 0"),
    ("dqn", "eps_decay_steps=0", "eps_decay_steps must be an int >= 1, got 0"),
    ("sac", "features=0", "features must be an int >= 1, got 0"),
    ("dqn", "max_grad_norm=inf", "max_grad_norm must be a finite number > 0, got inf"),
    ("sac", "polyak=0", "polyak must be a finite number in (0, 1], got 0.0"),
    ("sac", "init_alpha=-1", "init_alpha must be a finite number > 0, got -1.0"),
    ("sac", "target_entropy_per_dim=-inf", "target_entropy_per_dim must be a finite number in [-1000, 1000]"),
    ("sac", "warmup_steps=-1", "warmup_steps must be an int >= 0, got -1"),
    ("cqr-dqn-pi", "value=best", "valid values"),
    ("cqr-sac-pi", "pi_action=mode", "valid: sampled, mean"),
    ("sac", "eps_start=0.5", "eps_start: not sac-family settings"),
    ("sac", "v_f_max=-3", "v_f_max must be 0 (the scene's own v_f box) or a speed in (0, 15] m/s"),
    ("sac", "v_f_max=nan", "the pedestrian_crossing box's own top (its speed limit + 5), got nan"),
    ("sac", "v_f_max=15.5", "or a speed in (0, 15] m/s"),
    ("dqn", "v_f_max=8", "v_f_max sets the top of the SAC family's v_f box; dqn acts on the DQN family's grid"),
    ("dqn", "start_difficulty=0", "start_difficulty must be an int in 1..5 (the difficulty training starts at"),
    ("sac", "start_difficulty=6", "start_difficulty must be an int in 1..5"),
    ("qr-dqn", "start_difficulty=2.5", "--set 'start_difficulty=2.5': start_difficulty takes an int"),
]


@pytest.mark.parametrize("agent, setting, message", BAD_SETTINGS)
def test_every_setting_is_range_checked_before_any_work(tmp_path, capsys, agent, setting, message):
    extra = ["--set", "eps_start=0.1"] if setting == "eps_end=0.5" else []
    out = tmp_path / "run"
    err = refused(cli.main, ["--agent", agent, "--set", setting, *extra, "--out", str(out), "--no-progress"], capsys)
    assert message in err and not out.exists()


def test_v_f_max_sets_the_top_of_the_training_v_f_box_and_only_for_a_scene(tmp_path, capsys):
    cfg = RunConfig(agent="qr-sac", scenario="curved_road", settings=(("v_f_max", 14.0),))
    r = run.Run(cfg)
    assert tuple(map(float, r.env_params.dynamics.v_f_range)) == (-6.0, 14.0)
    assert float(r.agent.high[0]) == 14.0 and float(r.agent.low[0]) == -6.0
    default = run.Run(RunConfig(agent="qr-sac", scenario="curved_road")).env_params.dynamics.v_f_range
    assert float(default[1]) == 17.0 + 5.0  # 0, the default: the scene's own box
    err = refused(cli.main, ["--agent", "sac", "--env", "gymnax:Pendulum-v1", "--set", "v_f_max=3", "--out",
                             str(tmp_path / "run"), "--no-progress"], capsys)
    assert "v_f_max set a driving scene's params; gymnax:Pendulum-v1 is a gymnax task: leave it out" in err


def test_start_difficulty_is_where_the_curriculum_starts_and_only_for_a_scene(tmp_path, capsys):
    five = run.Run(RunConfig(agent="dqn", scenario="curved_road", settings=(("start_difficulty", 5),)))
    assert [int(five.loop.params_at(s).difficulty) for s in (0, 60_000, 400_000)] == [5, 5, 5]
    three = run.Run(RunConfig(agent="dqn", scenario="curved_road", settings=(("start_difficulty", 3),)))
    assert [int(three.loop.params_at(s).difficulty) for s in (0, 49_999, 50_000, 100_000, 400_000)] == [3, 3, 4, 5, 5]
    default = run.Run(RunConfig(agent="dqn", scenario="curved_road"))
    assert [int(default.loop.params_at(s).difficulty) for s in (0, 50_000, 200_000)] == [1, 2, 5]
    err = refused(cli.main, ["--agent", "dqn", "--env", "gymnax:CartPole-v1", "--set", "start_difficulty=5",
                             "--out", str(tmp_path / "run"), "--no-progress"], capsys)
    assert "start_difficulty set a driving scene's params; gymnax:CartPole-v1 is a gymnax task: leave it out" in err


def test_every_config_field_has_a_range():
    ranged = set(loop.LOOP_RANGES) | set(registry.RANGES)
    for cls in (loop.LoopConfig, *agents.FAMILIES.values()):
        for field in dataclasses.fields(cls):
            assert field.name in ranged or isinstance(field.default, str), f"{cls.__name__}.{field.name}"


def test_the_study_refuses_a_bad_setting_up_front(tmp_path, capsys):
    from benchmarks import study

    out = tmp_path / "study"
    err = refused(study.main, ["--agents", "dqn", "--scenes", "curved_road", "--set", "num_envs=0", "--out", str(out),
                               "--no-progress"], capsys)
    assert "num_envs must be an int >= 1, got 0" in err and not out.exists()


# ------------------------------------------------------------------ 6, 8: the command lines
def test_evaluate_and_claims_refuse_an_out_folder_before_the_work(tmp_path, capsys, monkeypatch):
    from benchmarks import claims

    ran = []
    monkeypatch.setattr(evaluate, "evaluation_log", lambda *a, **k: ran.append(1))
    err = refused(evaluate.main, ["--policy", "fixed", "--steps", "64", "--out", str(tmp_path)], capsys)
    assert f"out {tmp_path} is a folder" in err and not ran
    table = ROOT / "benchmarks/results/table1_jax.json"
    err = refused(claims.main, ["--jax", str(table), "--sumo", "none", "--out", str(tmp_path)], capsys)
    assert f"--out {tmp_path} is a folder" in err
    assert list(tmp_path.iterdir()) == []  # no DIR.PID.tmp beside or inside


def test_the_jax_main_job_refuses_an_out_that_is_a_file(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    err = refused(demo.main, ["--out", str(blocker), "--eval-steps", "0"], capsys)
    assert f"cannot write to {blocker}" in err


def test_table1_refuses_a_corrupt_policy_and_a_missing_checkpoints_folder(tmp_path, capsys):
    from benchmarks import figures, table1

    ck = tmp_path / "ck"
    corrupt = ck / "curved_road" / "sac" / "seed0" / "policy-seed0.msgpack"  # the first one table1 evaluates
    corrupt.parent.mkdir(parents=True)
    corrupt.write_bytes(b"\x00 not a policy")
    err = refused(table1.main, ["--steps", "64", "--checkpoints", str(ck), "--out", str(tmp_path / "o")], capsys)
    assert f"{corrupt} is not a readable jaxocc policy" in err
    nowhere = tmp_path / "nowhere"
    for main in (table1.main, figures.main, demo.main):
        err = refused(main, ["--checkpoints", str(nowhere), "--out", str(tmp_path / "o")], capsys)
        assert f"--checkpoints {nowhere}: no such folder" in err


def test_benchmarks_refuse_nonsense_numbers(capsys):
    from benchmarks import incentives, throughput

    assert "this machine has" in refused(throughput.main, ["--devices", "99"], capsys)
    assert "--devices 2 divides none" in refused(throughput.main, ["--devices", "2", "--batch-sizes", "3"], capsys)
    for jam in ("-50", "nan", "inf"):
        assert "--jam must be a finite number of seconds >= 0" in refused(incentives.main, ["--jam", jam], capsys)


@pytest.mark.parametrize("argv, message", [
    (["--steps", "1"], "--steps 1 is shorter than one episode of pedestrian_crossing (its time limit is 30 steps)"),
    (["--steps", "39", "--scenario", "curved_road"], "time limit is 40 steps"),
    (["--steps", "64", "--envs", "64"], "Pass --steps 1920 or more, or --envs 2 or fewer"),
])
def test_evaluate_refuses_too_few_steps_for_an_episode(capsys, argv, message):
    assert message in refused(evaluate.main, ["--policy", "fixed", *argv], capsys)


def test_evaluate_takes_fewer_envs_so_that_each_runs_an_episode():
    def envs(steps, scenario="curved_road", envs=None):
        return evaluate.whole_episode_envs(argparse.Namespace(steps=steps, scenario=scenario, envs=envs))

    assert envs(10_000) == 64 and envs(200) == 5 and envs(2560) == 64 and envs(2000, envs=50) == 50


# ------------------------------------------------------------------ 9: the API
@pytest.fixture(scope="module")
def scenes():
    crossing, curved = jaxocc.make("pedestrian_crossing"), jaxocc.make("curved_road")
    p, q = crossing.make_params(difficulty=5), curved.make_params(difficulty=5)
    key = jax.random.PRNGKey(0)  # the states' shapes are what the checks read
    return crossing, curved, p, q, jax.eval_shape(crossing.reset, key, p)[1], jax.eval_shape(curved.reset, key, q)[1]


def _layout(part, **changes):
    def change(layout):
        return layout.replace(**{part: getattr(layout, part).replace(**changes)})
    return change


BAD_PARAMS = [  # (scene, make_params fields or a layout change, the field named)
    ("pedestrian_crossing", dict(speed_scale=0), "speed_scale must be a finite number > 0, got 0"),
    ("pedestrian_crossing", dict(speed_scale=np.inf), "speed_scale"),
    ("pedestrian_crossing", dict(max_steps=0), "max_steps must be an int >= 1"),
    ("pedestrian_crossing", dict(max_steps=2.5), "max_steps"),
    ("curved_road", dict(dynamics=DynamicsParams(step_seconds=np.nan)), "dynamics.step_seconds must be a finite"),
    ("curved_road", dict(dynamics=DynamicsParams(tau_v=0.0)), "dynamics.tau_v"),
    ("curved_road", dict(dynamics=DynamicsParams(tau_l=-1.0)), "dynamics.tau_l"),
    ("curved_road", dict(dynamics=DynamicsParams(n_substeps=0)), "dynamics.n_substeps must be an int >= 1"),
    ("curved_road", dict(dynamics=DynamicsParams(accel_max=0.0)), "dynamics.accel_max"),
    ("curved_road", dict(dynamics=DynamicsParams(brake_max=np.inf)), "dynamics.brake_max"),
    ("curved_road", dict(dynamics=DynamicsParams(lateral_ratio=-0.1)), "dynamics.lateral_ratio"),
    ("curved_road", dict(dynamics=DynamicsParams(v_f_range=(20.0, -6.0))), "dynamics.v_f_range must be a pair"),
    ("curved_road", dict(dynamics=DynamicsParams(l_f_range=(np.nan, 1.5))), "dynamics.l_f_range"),
    ("curved_road", dict(grid=GridParams(resolution=np.inf)), "grid.resolution"),
    ("curved_road", dict(grid=GridParams(behind=np.nan)), "grid.behind"),
    ("curved_road", dict(grid=GridParams(max_range=np.inf)), "grid.max_range"),
    ("curved_road", dict(temperature=np.inf, smooth=True), "temperature must be >= 0 and finite"),
    ("pedestrian_crossing", _layout("pedestrians", count=-1), "layout.pedestrians.count must be an int >= 1, got -1"),
    ("pedestrian_crossing", _layout("pedestrians", radius=0.0), "layout.pedestrians.radius"),
    ("pedestrian_crossing", _layout("pedestrians", speed_range=(2.0, 1.0)), "layout.pedestrians.speed_range"),
    ("pedestrian_crossing", _layout("pedestrians", spawn_time_range=(-1.0, 8.0)), "pedestrians.spawn_time_range"),
    ("pedestrian_crossing", _layout("occluder", gap=(4.0, 3.0, 2.0, 1.5, -1.0)), "layout.occluder.gap[4]"),
    ("pedestrian_crossing", _layout("crosswalk", width=0.0), "layout.crosswalk.width"),
    ("pedestrian_crossing", _layout("road", length=0.0), "layout.road.length"),
    ("pedestrian_crossing", _layout("road", speed_limit=np.nan), "layout.road.speed_limit"),
    ("pedestrian_crossing", _layout("road", lanes_left=-1), "layout.road.lanes_left"),
    ("pedestrian_crossing", _layout("ego", width=0.0), "layout.ego.width"),
    ("curved_road", _layout("road", curve_radius=0.0), "layout.road.curve_radius"),
    ("curved_road", _layout("barrier", gap=(6.0, np.nan, 3.0, 1.5, 0.5)), "layout.barrier.gap[1]"),
    ("curved_road", _layout("stopped_vehicle", prob=1.5), "stopped_vehicle.prob must be a finite number in [0, 1]"),
    ("curved_road", _layout("stopped_vehicle", cruise_speed=0.0), "layout.stopped_vehicle.cruise_speed"),
    ("curved_road", _layout("stopped_vehicle", clear_time_range=(10.0, 4.0)), "stopped_vehicle.clear_time_range"),
    ("curved_road", lambda layout: layout.replace(time_limit=0), "layout.time_limit"),
]


@pytest.mark.parametrize("scene, fields, message", BAD_PARAMS)
def test_every_params_field_is_range_checked_where_it_is_made(scene, fields, message):
    env = jaxocc.make(scene)
    if callable(fields):
        fields = dict(layout=fields(env.layout))
    with pytest.raises(ValueError) as info:
        env.make_params(**fields)
    assert message in str(info.value)


@pytest.mark.parametrize("field, value", [("slip", 1.5), ("cliff_reward", np.nan), ("max_steps", 0)])
def test_the_cliff_walk_params_are_range_checked(field, value):
    from jaxocc.sim.cliffwalk import CliffParams, CliffWalk

    with pytest.raises(ValueError, match=f"^{field} must be"):
        CliffWalk().reset(jax.random.PRNGKey(0), CliffParams(**{field: value}))


def test_traced_params_are_not_checked():
    env = jaxocc.make("pedestrian_crossing")

    @jax.jit
    def scale(s, tau):  # a zero would be refused where it is concrete
        return env.make_params(speed_scale=s, dynamics=DynamicsParams(tau_v=tau)).speed_scale

    assert float(scale(0.0, 0.0)) == 0.0


def test_a_state_of_the_other_scene_is_refused(scenes):
    crossing, curved, p, q, crossing_state, curved_state = scenes
    action = jnp.array([8.0, 0.0])
    with pytest.raises(ValueError, match="the state is not one of scene 'pedestrian_crossing': it has 0 pedestrians"):
        crossing.step(jax.random.PRNGKey(1), curved_state, action, p)
    with pytest.raises(ValueError, match="the state is not one of scene 'curved_road'"):
        jax.eval_shape(curved.step_env, None, crossing_state, action, q)  # traced, as under jit
    with pytest.raises(TypeError, match="state must be an EnvState"):
        crossing.step_env(None, (1, 2), action, p)
    with pytest.raises(ValueError, match="params are for scene 'curved_road'"):
        crossing.make_params(layout=curved.layout)


def test_policy_act_checks_the_shape_and_flags_a_nan_observation():
    policy = policies.load(SHIPPED)
    with pytest.raises(ValueError, match=r"reads observations \(\.\.\., 32, 32, 4\), got shape \(32, 32, 3\)"):
        policy.act(jnp.zeros((32, 32, 3)))
    obs = jnp.zeros((2, 32, 32, 4)).at[1, 5, 5, 0].set(jnp.nan)
    action = np.asarray(policy.act(obs))
    assert np.all(np.isfinite(action[0])) and np.all(np.isnan(action[1]))  # the env flags a NaN action


def test_sumo_env_checks_as_the_jax_env_does(tmp_path, scenes):
    from sumo_bridge import SumoEnv

    _, curved, _, _, _, curved_state = scenes
    with pytest.raises(ValueError, match="params are for scene 'curved_road' but this env is 'pedestrian_crossing'"):
        SumoEnv("pedestrian_crossing", layout=curved.layout, cache=tmp_path)
    env = SumoEnv("pedestrian_crossing", difficulty=5, cache=tmp_path)
    try:
        for seed in (None, 2**40, -1, 1.5):
            with pytest.raises(ValueError, match=r"seed must be an int in \[0, 2147483647\]"):
                env.reset(seed=seed)
        with pytest.raises(ValueError, match="the state is not one of scene 'pedestrian_crossing'"):
            env.reset(scene=curved_state)
    finally:
        env.close()
