"""The training CLI: checkpoints, kill-and-resume, exported policies, sharding, bad input."""
import json
import os
import pathlib
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import refused
from jaxocc import training
from jaxocc.agents import policies
from jaxocc.training.checkpoints import load_checkpoint, save_checkpoint
from jaxocc.training.cli import main
from jaxocc.training.run import Run

ROOT = pathlib.Path(__file__).resolve().parents[1]
# Small settings: 4 envs x 10 vector steps per chunk, 4 chunks, updates from env step 40.
SMALL = (("buffer_size", 400), ("features", 32), ("learning_starts", 40), ("n_quantiles", 4), ("num_envs", 4))


def small(agent="qr-dqn", **kw):
    settings = SMALL if agent != "sac" and agent != "dqn" else tuple(s for s in SMALL if s[0] != "n_quantiles")
    fields = dict(agent=agent, steps=160, chunk=10, checkpoint_every=40, settings=settings)
    return training.RunConfig(**{**fields, **kw}).validate()


def leaves(tree):
    return [np.asarray(x) for x in jax.tree.leaves(tree)]


def assert_trees_equal(a, b):
    for x, y in zip(leaves(a), leaves(b), strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.slow
@pytest.mark.parametrize("agent", ["cqr-dqn-pi", "cqr-sac-tau"])
def test_kill_and_resume_ends_with_exactly_the_params_of_an_uninterrupted_run(tmp_path, agent):
    cfg = small(agent)
    whole = training.train(cfg, tmp_path / "whole", progress=False)
    training.train(cfg, tmp_path / "killed", progress=False, stop_after_chunks=2)  # "killed" after 2 chunks
    lines = (tmp_path / "killed" / "metrics.jsonl").read_text().splitlines()
    assert len(lines) == 2 and not (tmp_path / "killed" / "policy-seed0.msgpack").exists()
    resumed = training.train(cfg, tmp_path / "killed", resume=True, progress=False)
    assert_trees_equal(whole, resumed)
    # the metrics log is whole too: one line per chunk, none lost or repeated
    steps = [json.loads(l)["env_steps"] for l in (tmp_path / "killed" / "metrics.jsonl").read_text().splitlines()]
    assert steps == [40, 80, 120, 160]
    # the exported policy acts like the trained agent
    policy = policies.load(tmp_path / "killed" / "policy-seed0.msgpack")
    run = Run(cfg)
    obs = jax.random.uniform(jax.random.PRNGKey(0), (3,) + run.obs_shape)
    params = jax.tree.map(lambda x: x[0], run.agent.policy_params(resumed.agent))
    np.testing.assert_allclose(np.asarray(policy.act(obs)), np.asarray(run.agent.act(params, obs)), atol=1e-6)
    assert policy.act(obs).shape == (3, 2) and policy.agent == agent and policy.scenario == "pedestrian_crossing"
    with pytest.raises(policies.PolicyFileError, match="shape"):
        policy.check_obs_shape((16, 16, 4))


@pytest.mark.slow
def test_checkpoint_round_trip_and_refusals(tmp_path):
    cfg = small("qr-dqn", steps=40)
    out = tmp_path / "run"
    ts = training.train(cfg, out, progress=False)
    ckpt = out / "checkpoint.msgpack"
    restored, chunks = load_checkpoint(ckpt, Run(cfg))
    assert chunks == 1
    assert_trees_equal(ts, restored)
    # another config
    other = small("qr-dqn", steps=40, settings=SMALL[:-1] + (("num_envs", 8),))
    with pytest.raises(training.CheckpointError, match="different config.*num_envs: checkpoint 4, now 8"):
        training.train(other, out, resume=True, progress=False)
    with pytest.raises(training.CheckpointError, match="different config.*agent"):
        training.train(small("cqr-dqn-pi", steps=40), out, resume=True, progress=False)
    # a run directory is never overwritten
    with pytest.raises(FileExistsError, match="--resume"):
        training.train(cfg, out, progress=False)
    # truncated and corrupt files
    data = ckpt.read_bytes()
    ckpt.write_bytes(data[: len(data) // 2])
    with pytest.raises(training.CheckpointError, match="truncated or corrupt"):
        load_checkpoint(ckpt, Run(cfg))
    ckpt.write_bytes(b"not a checkpoint at all")
    with pytest.raises(training.CheckpointError, match="truncated or corrupt"):
        load_checkpoint(ckpt, Run(cfg))
    # a broken policy file
    pol = out / "policy-seed0.msgpack"
    pol.write_bytes(pol.read_bytes()[:100])
    with pytest.raises(policies.PolicyFileError, match="truncated or corrupt"):
        policies.load(pol)
    with pytest.raises(policies.PolicyFileError, match="no policy file"):
        policies.load(out / "missing.msgpack")


@pytest.mark.slow
def test_a_nan_loss_stops_training_and_keeps_the_last_good_checkpoint(tmp_path):
    """A run whose loss turns non-finite stops with TrainingError and leaves its checkpoint as it was.
    (The settings' ranges refuse a learning rate that diverges, so the divergence is made by hand:
    a checkpoint whose weights are finite but 1e20 times too large overflows in the next update.)"""
    cfg = small("qr-dqn", steps=400)
    out = tmp_path / "nan"
    training.train(cfg, out, progress=False, stop_after_chunks=1)
    ts, chunks = load_checkpoint(out / "checkpoint.msgpack", Run(cfg))
    blown = ts._replace(agent=ts.agent._replace(params=jax.tree.map(lambda x: x * 1e20, ts.agent.params)))
    save_checkpoint(out / "checkpoint.msgpack", cfg, blown, chunks)
    with pytest.raises(training.TrainingError, match=r"NaN or inf in the chunk ending at env step \d+"):
        training.train(cfg, out, resume=True, progress=False)
    kept, kept_chunks = load_checkpoint(out / "checkpoint.msgpack", Run(cfg))
    assert kept_chunks == chunks == 1
    assert_trees_equal(kept.agent.params, blown.agent.params)
    assert all(np.all(np.isfinite(x)) for x in leaves(kept.agent.params))


@pytest.mark.slow
def test_seeds_sharded_over_two_devices_equal_the_unsharded_run(tmp_path):
    """--seeds 2 over 2 XLA host devices gives the policies of the same run on one device, to float
    rounding: each device runs a batch of one seed, which XLA compiles differently from two
    (measured: at most 3e-6 apart after 20 updates)."""
    args = ["--agent", "qr-dqn", "--steps", "80", "--seeds", "2", "--chunk", "10", "--no-progress"]
    args += [a for k, v in SMALL for a in ("--set", f"{k}={v}")]
    script = ("import jax, sys; from jaxocc import train; print('devices', jax.device_count()); "
              "train.main(sys.argv[1:])")
    for n in (1, 2):
        env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={n}", PYTHONPATH=str(ROOT))
        res = subprocess.run([sys.executable, "-c", script, *args, "--out", str(tmp_path / f"d{n}")],
                             env=env, capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stderr
        assert f"devices {n}" in res.stdout
    for seed in (0, 1):
        a = policies.load(tmp_path / "d1" / f"policy-seed{seed}.msgpack").params
        b = policies.load(tmp_path / "d2" / f"policy-seed{seed}.msgpack").params
        for x, y in zip(leaves(a), leaves(b), strict=True):
            np.testing.assert_allclose(x, y, rtol=1e-4, atol=2e-5)
    a0 = leaves(policies.load(tmp_path / "d1" / "policy-seed0.msgpack").params)
    a1 = leaves(policies.load(tmp_path / "d1" / "policy-seed1.msgpack").params)
    assert any(not np.array_equal(x, y) for x, y in zip(a0, a1))  # the seeds are independent


@pytest.mark.parametrize("argv, message", [
    (["--agent", "ppo"], "unknown agent 'ppo'; valid agents: sac, qr-sac"),
    (["--agent", "dqn", "--scenario", "highway"], "unknown scenario 'highway'; valid scenarios"),
    (["--agent", "dqn", "--steps", "0"], "steps must be > 0"),
    (["--agent", "dqn", "--seeds", "-1"], "seeds must be > 0"),
    (["--agent", "dqn", "--set", "batch_size=512", "--set", "buffer_size=100"], "larger than the buffer"),
    (["--agent", "dqn", "--set", "speed=3"], "expected KEY=VALUE with KEY one of"),
    (["--agent", "dqn", "--set", "lr=fast"], "lr takes a float"),
    (["--agent", "dqn", "--set", "polyak=0.1"], "polyak: not dqn-family settings"),
])
def test_bad_input_gets_a_clear_error(tmp_path, capsys, argv, message):
    assert message in refused(main, argv + ["--out", str(tmp_path / "x"), "--no-progress"], capsys)
    assert not (tmp_path / "x").exists()


def test_resume_without_a_checkpoint(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--agent", "dqn", "--out", str(tmp_path / "none"), "--resume", "--no-progress"])
    assert "no checkpoint at" in capsys.readouterr().err


def test_curriculum_raises_difficulty_every_period():
    run = Run(small("qr-dqn", settings=SMALL + (("curriculum_period", 50),)))
    got = [int(run.loop.params_at(jnp.int32(s)).difficulty) for s in (0, 49, 50, 149, 150, 199, 200, 10_000)]
    assert got == [1, 1, 2, 3, 4, 4, 5, 5]
    default = Run(small("qr-dqn"))
    assert int(default.loop.params_at(jnp.int32(199_999)).difficulty) == 4
    assert int(default.loop.params_at(jnp.int32(200_000)).difficulty) == 5


@pytest.mark.slow
def test_snapshots_are_the_policies_at_each_checkpoint_and_do_not_change_the_training(tmp_path):
    cfg = small("qr-dqn", steps=80)
    plain = training.train(cfg, tmp_path / "plain", progress=False)
    snapped = training.train(cfg, tmp_path / "snapped", progress=False, snapshots=True)
    assert_trees_equal(plain, snapped)
    names = sorted(p.name for p in (tmp_path / "snapped" / "snapshots").iterdir())
    assert names == ["policy-seed0-40.msgpack", "policy-seed0-80.msgpack"]
    assert not (tmp_path / "plain" / "snapshots").exists()
    last = policies.load(tmp_path / "snapped" / "snapshots" / "policy-seed0-80.msgpack")
    final = policies.load(tmp_path / "snapped" / "policy-seed0.msgpack")
    obs = jax.random.uniform(jax.random.PRNGKey(1), (5,) + Run(cfg).obs_shape)
    np.testing.assert_array_equal(np.asarray(last.act(obs)), np.asarray(final.act(obs)))
    first = policies.load(tmp_path / "snapped" / "snapshots" / "policy-seed0-40.msgpack")
    assert first.meta["env_steps"] == 40 and last.meta["env_steps"] == 80
