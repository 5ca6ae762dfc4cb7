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
    (["--variant", "updates_per_step=4"], "with --updates-per-step"),
    (["--set", "batch_size=0"], "batch_size"),
])
def test_a_bad_variant_is_refused_before_any_timing(args, message, capsys, tmp_path):
    assert message in refused(train_speed.main, [*args, "--out", str(tmp_path)], capsys)
    assert not (tmp_path / "train_speed.json").exists()


@pytest.mark.slow
def test_a_variant_with_a_baseline_times_the_working_tree_with_it(tmp_path):
    """--baseline HEAD --variant batch_size=32: HEAD's default run (batch 64) against the working
    tree's with the variant (batch 32), each in a child process; the record names both sides."""
    train_speed.main(["--families", "dqn", "--scenes", "pedestrian_crossing", "--chunks", "1", "--rounds", "1",
                      "--baseline", "HEAD", "--variant", "batch_size=32", "--out", str(tmp_path)])
    record = json.loads((tmp_path / "train_speed.json").read_text())
    (row,) = record["baseline"]
    assert (row["old_settings"], row["new_settings"]) == ({}, {"batch_size": 32})
    assert [r["batch_size"] for r in row["old_runs"]] == [64] and [r["batch_size"] for r in row["new_runs"]] == [32]
    assert row["old_over_new"]["update_ms"] == row["old"]["update_ms"] / row["new"]["update_ms"] > 0
    assert record["results"][0]["batch_size"] == 32 and record["variants"] == []
