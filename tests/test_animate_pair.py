"""benchmarks.animate_pair: the paired-episode GIF (real SUMO and JAX) and its choice of episodes."""
import json

import pytest
from PIL import Image

from benchmarks import animate_pair


def test_the_first_mismatches_of_a_policy_are_taken_from_a_sumo_gap_json(tmp_path):
    gap = tmp_path / "gap.json"
    row = {"policy": "aware", "scene": "pedestrian_crossing", "difficulty": 5, "scene_seed": 0}
    gap.write_text(json.dumps({"groups": [
        {**row, "name": "fixed", "mismatches": [{"episode": 1}]},
        {**row, "name": "aware", "mismatches": [{"episode": 7}, {"episode": 9}, {"episode": 34}]},
        {**row, "name": "aware", "skipped": "policy file missing"}]}))
    assert animate_pair.mismatched(gap, "aware", 2) == [("aware", "pedestrian_crossing", 5, 0, 7),
                                                         ("aware", "pedestrian_crossing", 5, 0, 9)]
    with pytest.raises(SystemExit) as e:
        animate_pair.main(["--mismatches", str(gap), "--name", "naive"])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        animate_pair.main(["--policy", "aware"])  # no episode
    assert e.value.code == 2


@pytest.mark.slow
def test_a_paired_episode_becomes_a_gif_of_both_simulators(tmp_path):
    [path] = animate_pair.main(["--policy", "fixed", "--episode", "3", "--out", str(tmp_path)])
    env, params, jax_frames, sumo_frames, _ = animate_pair.run_pair("fixed", "pedestrian_crossing", 5, 0, 3)
    with Image.open(path) as im:
        assert im.n_frames == max(len(jax_frames), len(sumo_frames)) > 1
