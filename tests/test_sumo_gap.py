"""benchmarks.sumo_gap on real eval_sumo records (made here, by this code: records of another
simulator are not replayed): the paired episodes that end differently, classed by the ego's
drive; bad input refused."""
import json
import shutil
import subprocess
import sys

import pytest

from benchmarks import eval_sumo, sumo_gap

SHIPPED = "checkpoints/pedestrian_crossing/cqr-dqn-pi/seed0/policy-seed0.msgpack"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """An eval_sumo run at the crossing: the fixed planner and a copy of a shipped policy, 100
    episodes each (its folder)."""
    out = tmp_path_factory.mktemp("sumo")
    policy = out / "policy.msgpack"
    shutil.copy(SHIPPED, policy)
    eval_sumo.main(["--agents", "fixed", "--policy", f"mine={policy}", "--scenes", "pedestrian_crossing",
                    "--episodes", "100", "--out", str(out), "--no-progress"])
    return out


@pytest.mark.slow
def test_the_fixed_planner_s_mismatches_are_all_the_same_drive(run, tmp_path):
    """The fixed planner drives the same whatever it sees, so every episode that ends differently
    is a pedestrian's walk; the counts match eval_sumo's own paired agreement."""
    [row] = sumo_gap.main(["--records", str(run / "episodes.jsonl"), "--names", "fixed", "--scenes",
                           "pedestrian_crossing", "--out", str(tmp_path / "gap.json")])
    per_seed = json.loads((run / "table1_sumo.json").read_text())["table"]["pedestrian_crossing"]["fixed"]["per_seed"][0]
    assert row["episodes"] == per_seed["episodes"] == 100
    assert row["sumo_collisions"] == round(per_seed["sumo"]["collision_pct"])
    assert row["jax_collisions"] == round(per_seed["jax"]["collision_pct"])
    assert 100 - len(row["mismatches"]) == round(per_seed["agreement"]["same_outcome_pct"])
    assert row["sumo_only"] + row["jax_only"] == len(row["mismatches"])
    assert row["sumo_collisions"] == row["both_collided"] + row["sumo_only"]
    assert row["same_drive"] == len(row["mismatches"]) and row["drove_apart"] == 0
    # The gap against JAX with the pedestrians' variety on, beside the paired gap (100 episodes: points = counts).
    assert row["gap_points"] == pytest.approx(row["sumo_collisions"] - row["jax_collisions"])
    assert row["gap_vs_variety_points"] == pytest.approx(row["sumo_collisions"] - row["jax_variety_collisions"])
    assert 0 <= row["jax_variety_collisions"] <= 100
    for d in row["mismatches"]:
        assert d["apart_at_step"] is None and d["offsets_compared"]
        assert d["sumo_length"] != d["jax_length"]
    assert json.loads((tmp_path / "gap.json").read_text())["groups"] == [row]


def test_compare_classes_a_drive_by_speed_and_offset():
    def rec(collision, speeds, offsets):
        return {"episode": 3, "collision": collision, "length": len(speeds), "speeds": speeds, "offsets": offsets}
    assert sumo_gap.compare(rec(False, [10, 10], [0, 0]), rec(False, [10, 9], [0, 1])) is None  # same outcome
    d = sumo_gap.compare(rec(True, [10, 10], [0, 0]), rec(False, [10, 10, 10], [0, 0, 0]))
    assert d["collided_in"] == "sumo" and d["kind"] == "same drive" and d["offsets_compared"]
    d = sumo_gap.compare(rec(True, [10, 10, 10], [0, 0, 0]), rec(False, [10, 10, 10], [0, 0.5, 0.5]))
    assert d["kind"] == "drove apart" and d["apart_at_step"] == 1  # same speeds, a lateral move
    d = sumo_gap.compare(rec(False, [10, 10, 7], [0, 0, 0]), rec(True, [10, 8], [0, 0]))
    assert d["collided_in"] == "jax" and d["apart_at_step"] == 1


@pytest.mark.slow
def test_a_changed_policy_file_is_skipped_not_replayed(run, tmp_path):
    policy = tmp_path / "policy.msgpack"
    shutil.copy(SHIPPED, policy)
    lines = [json.loads(line) for line in (run / "episodes.jsonl").read_text().splitlines()]
    mine = [dict(r, policy=str(policy)) for r in lines if r["name"] == "mine"][:3]
    records = tmp_path / "episodes.jsonl"
    records.write_text("".join(json.dumps(r) + "\n" for r in mine))
    [row] = sumo_gap.main(["--records", str(records)])
    assert "skipped" not in row and row["episodes"] == 3
    assert row["sumo_collisions"] == sum(r["collision"] for r in mine)
    policy.write_bytes(policy.read_bytes() + b"\x00")
    [row] = sumo_gap.main(["--records", str(records)])
    assert "has changed since these SUMO episodes" in row["skipped"]
    policy.unlink()
    [row] = sumo_gap.main(["--records", str(records)])
    assert "is missing" in row["skipped"]


@pytest.fixture
def one_record(tmp_path):
    rec = {"name": "fixed", "policy": "fixed", "policy_sha256": "", "fingerprint": "", "scene": "curved_road",
           "difficulty": 5, "seed": 0, "episode": 0, "return": 1.0, "length": 1, "collision": False,
           "success": True, "truncated": True, "rewards": [1.0], "speeds": [10.0], "accels": [0.0]}
    path = tmp_path / "episodes.jsonl"
    path.write_text(json.dumps(rec) + "\n")
    return str(path)


@pytest.mark.parametrize("args, message", [
    (["--records", "nowhere/episodes.jsonl"], "run python -m benchmarks.eval_sumo first"),
    (["--records", None, "--scenes", "roundabout"], "valid scenes: pedestrian_crossing, curved_road"),
    (["--records", None, "--names", "ppo"], "no episodes in"),
])
def test_bad_input_exits_2(args, message, tmp_path, one_record):
    args = [one_record if a is None else a for a in args]
    done = subprocess.run([sys.executable, "-m", "benchmarks.sumo_gap", *args, "--out", str(tmp_path / "g.json")],
                          capture_output=True, text=True)
    assert done.returncode == 2 and message in done.stderr


def test_a_repeated_record_is_counted_once_with_a_note(tmp_path, one_record, capsys):
    """Two runs' files joined hold each episode twice: each is counted once, and the note says so."""
    line = open(one_record).read()
    other = json.loads(line) | {"episode": 1}
    joined = tmp_path / "joined.jsonl"
    joined.write_text(line + line + json.dumps(other) + "\n" + line)
    records, repeats = sumo_gap.unique_records([json.loads(x) for x in joined.read_text().splitlines()])
    assert repeats == 2 and [r["episode"] for r in records] == [0, 1]
    [row] = sumo_gap.main(["--records", str(joined), "--out", str(tmp_path / "g.json")])
    assert row["episodes"] == 2
    assert "holds 2 record(s) of an episode already in it" in capsys.readouterr().err


def test_a_folder_as_out_gets_sumo_gap_json(tmp_path, one_record):
    folder = tmp_path / "gap"
    folder.mkdir()
    [row] = sumo_gap.main(["--records", one_record, "--out", str(folder)])
    assert json.loads((folder / "sumo_gap.json").read_text())["groups"] == [row]
