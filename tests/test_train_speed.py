"""benchmarks.train_speed's options: a --variant is a setting of the timed agents, checked before any timing."""
import pytest
from conftest import refused

from benchmarks import train_speed


@pytest.mark.parametrize("args, message", [
    (["--variant", "colour=red"], "colour"),
    (["--families", "dqn", "--variant", "critic_encoder=shared"], "not dqn-family settings"),
    (["--families", "sac", "--variant", "critic_encoder=both"], "unknown critic_encoder 'both'"),
    (["--variant", "critic_encoder=shared", "--families", "sac", "--baseline", "HEAD"], "one comparison at a time"),
])
def test_a_bad_variant_is_refused_before_any_timing(args, message, capsys, tmp_path):
    assert message in refused(train_speed.main, [*args, "--out", str(tmp_path)], capsys)
    assert not (tmp_path / "train_speed.json").exists()
