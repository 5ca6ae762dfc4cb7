"""benchmarks.train_speed's options: a --variant is a setting of the timed agents, checked before any timing;
with --baseline it is the working tree's side of the comparison."""
import json

import pytest
from conftest import refused

from benchmarks import train_speed


@pytest.mark.parametrize("args, message", [
    (["--variant", "colour=red"], "colour"),
    (["--families", "dqn", "--variant", "critic_encoder=shared"], "not dqn-family settings"),
    (["--families", "sac", "--variant", "critic_encoder=both"], "unknown critic_encoder 'both'"),
    (["--variant", "updates_per_step=4"], "is --updates-per-step's, not a setting"),
    (["--set", "batch_size=0"], "batch_size must be an int >= 1"),
    (["--baseline", "no-such-revision"], "is not a commit of this clone"),
])
def test_a_bad_variant_is_refused_before_any_timing(args, message, capsys, tmp_path):
    assert message in refused(train_speed.main, [*args, "--out", str(tmp_path)], capsys)
    assert not (tmp_path / "train_speed.json").exists()


@pytest.mark.slow
def test_a_variant_with_a_baseline_times_the_working_tree_with_it(tmp_path):
    """--baseline HEAD --set num_envs=8 --variant batch_size=32: HEAD's run with 8 envs (batch 64)
    against the working tree's with 8 envs and batch 32, each in a child process; the record names
    both sides, the revision's commit and the arguments."""
    train_speed.main(["--families", "dqn", "--scenes", "pedestrian_crossing", "--chunks", "1", "--rounds", "1",
                      "--baseline", "HEAD", "--set", "num_envs=8", "--variant", "batch_size=32",
                      "--out", str(tmp_path)])
    record = json.loads((tmp_path / "train_speed.json").read_text())
    (row,) = record["baseline"]
    assert (row["old_settings"], row["new_settings"]) == ({"num_envs": 8}, {"batch_size": 32, "num_envs": 8})
    assert [(r["num_envs"], r["batch_size"]) for r in row["old_runs"]] == [(8, 64)]
    assert [(r["num_envs"], r["batch_size"]) for r in row["new_runs"]] == [(8, 32)]
    assert len(row["commit"]) == 40 and record["args"]["variant"] == {"batch_size": 32}
    assert row["old_over_new"]["update_ms"] == row["old"]["update_ms"] / row["new"]["update_ms"] > 0
    assert record["results"][0]["batch_size"] == 32 and record["variants"] == []


def test_a_setting_the_baseline_lacks_is_refused_by_name(tmp_path, capsys):
    """A --set that the revision's jaxocc does not know: its child refuses it, before any timing,
    and the benchmark says which side failed and why."""
    try:
        train_speed.resolve_commit("efbf5ca^")
    except train_speed.BaselineError:
        pytest.skip("this clone lacks efbf5ca^ (shallow)")
    with pytest.raises(SystemExit) as exit_:
        train_speed.main(["--families", "sac", "--scenes", "curved_road", "--baseline", "efbf5ca^",
                          "--set", "critic_encoder=shared", "--out", str(tmp_path)])
    assert "an older revision's jaxocc does not know" in str(exit_.value)
    assert "critic_encoder" in capsys.readouterr().err
    assert not (tmp_path / "train_speed.json").exists()
