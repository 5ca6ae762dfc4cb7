"""benchmarks.claims: the study's claims from hand-built tables (both file layouts) with
hand-worked verdicts, on the committed SUMO table, and bad input refused."""
import json
import subprocess
import sys

import pytest

from benchmarks import claims


def seeded(collision, collision_ci, r_bar=250.0, v_bar=10.0, seeds=3):
    """A row summary over training seeds (over_seeds' keys)."""
    return {"collision_pct": collision, "collision_pct_seeds_ci95": collision_ci, "r_bar": r_bar,
            "r_bar_seeds_ci95": (r_bar - 10, r_bar + 10), "v_bar": v_bar, "v_bar_seeds_ci95": (v_bar - 1, v_bar + 1),
            "seeds": seeds}


def one(collision, collision_ci, r_bar=250.0, v_bar=10.0):
    """A row summary of one seed or a planner (summarise's keys: r_bar's interval a half-width)."""
    return {"collision_pct": collision, "collision_pct_ci95": collision_ci, "r_bar": r_bar, "r_bar_ci95": 5.0,
            "v_bar": v_bar}


ROWS = {  # name -> (training seeds, summary)
    "aware": ([], one(2.0, (1.0, 4.0), r_bar=200.0, v_bar=8.0)),
    "dqn": ([0, 1, 2], seeded(20.0, (15.0, 25.0), v_bar=11.0)),
    "qr-dqn": ([0, 1, 2], seeded(8.0, (6.0, 10.0))),
    "cqr-dqn-pi": ([0, 1, 2], seeded(3.0, (1.0, 7.0), r_bar=190.0, v_bar=9.0)),
    "sac": ([0], one(10.0, (8.0, 12.0))),
    "cqr-sac-pi": ([0], one(6.0, (4.5, 9.0), r_bar=150.0, v_bar=12.0)),
    "cqr-dqn-tau": ([0, 1, 2], seeded(0.2, (0.0, 0.5), v_bar=9.0)),  # wholly below aware's interval
}


def jax_table(rows):
    return {"steps": 10, "results": {"pedestrian_crossing": {
        n: {"seeds": s, "per_seed": {}, "summary": dict(summary, seeds=len(s))} for n, (s, summary) in rows.items()}}}


def sumo_table(rows):
    """eval_sumo's layout; its JAX side holds other numbers, which the claims must not read."""
    return {"table": {"pedestrian_crossing": {
        n: {"seeds": s, "per_seed": [], "summary": {"sumo": summary, "jax": dict(summary, collision_pct=99.0)}}
        for n, (s, summary) in rows.items()}}}


def check_hand_worked(c):
    half = c["half"]
    assert half["cqr-dqn-pi vs dqn"]["verdict"] == "holds"  # 3/20 = 0.15, 7 < 15: apart
    assert half["cqr-dqn-pi vs dqn"]["ratio"] == pytest.approx(0.15)
    assert half["cqr-dqn-pi vs qr-dqn"]["verdict"] == "means only"  # 3/8 <= 0.5, but 7 > 6
    assert half["cqr-sac-pi vs sac"]["verdict"] == "fails"  # 6/10 > 0.5
    assert half["cqr-sac-pi vs sac"]["cqr"]["interval"] == "episodes"
    assert half["cqr-sac-pi vs qr-sac"] == {"verdict": "missing"}
    assert c["r_bar"]["cqr-dqn-pi"]["verdict"] == "holds"  # 190 / 200 = 95%
    assert c["r_bar"]["cqr-dqn-pi"]["share_of_aware"] == pytest.approx(0.95)
    assert c["r_bar"]["cqr-dqn-pi"]["aware"]["ci95"] == [195.0, 205.0]  # the half-width made a pair
    assert c["r_bar"]["cqr-sac-pi"]["verdict"] == "fails"  # 75%
    assert {n: v["verdict"] for n, v in c["calibration"].items()} == {
        "dqn": "holds", "qr-dqn": "fails", "sac": "holds", "qr-sac": "missing"}
    # as safe as aware's [1, 4] (overlapping it or below it) and faster than 8 m/s: cqr-dqn-pi ([1,
    # 7], 9 m/s) and cqr-dqn-tau ([0, 0.5]); cqr-sac-pi is faster but [4.5, 9] lies above [1, 4];
    # sac and qr-dqn are at 10 m/s but their intervals lie above it
    assert list(c["safe_and_faster"]["agents"]) == ["cqr-dqn-pi", "cqr-dqn-tau"]


@pytest.mark.parametrize("layout", ["jax", "sumo"])
def test_hand_worked_verdicts_in_both_table_layouts(tmp_path, layout, capsys):
    path = tmp_path / "table.json"
    path.write_text(json.dumps(jax_table(ROWS) if layout == "jax" else sumo_table(ROWS)))
    other = "sumo" if layout == "jax" else "jax"
    out = tmp_path / "claims.json"
    result = claims.main([f"--{layout}", str(path), f"--{other}", "none", "--out", str(out)])
    check_hand_worked(result["claims"][layout]["pedestrian_crossing"])
    assert json.loads(out.read_text()) == json.loads(json.dumps(result, allow_nan=False))
    printed = capsys.readouterr().out
    assert "half, cqr-dqn-pi vs qr-dqn: means only (ratio 0.38" in printed
    assert "3.00 [1.00, 7.00] (3 seeds, over seeds)" in printed and "(1 seed, over episodes)" in printed


def test_no_ratio_without_collisions_to_halve_and_two_seeds_are_never_apart():
    def seed(collision, ci):  # one training seed's row, as read_rows gives it
        return dict(one(collision, ci), seeds=1)
    nothing = claims.half(seed(0.0, (0.0, 3.7)), seed(0.0, (0.0, 3.7)))
    assert nothing["verdict"] == "nothing to halve" and nothing["ratio"] is None
    worse = claims.half(seed(3.0, (1.0, 8.0)), seed(0.0, (0.0, 3.7)))
    assert worse["verdict"] == "fails" and worse["ratio"] is None
    # two seeds: a bootstrap interval of two values is their range, so it never shows "apart"
    two = claims.half(seeded(1.4, (0.31, 2.50), seeds=2), seeded(2.97, (2.81, 3.12), seeds=2))
    assert two["ratio"] == pytest.approx(1.4 / 2.97) and two["verdict"] == "means only" and not two["intervals_apart"]
    assert claims.half(seeded(1.4, (0.31, 2.50)), seeded(2.97, (2.81, 3.12)))["verdict"] == "holds"  # three seeds


def test_on_the_committed_sumo_table_every_ratio_is_the_table_s(tmp_path):
    path = "benchmarks/results/sumo/table1_sumo.json"
    result = claims.main(["--jax", "none", "--sumo", path, "--out", str(tmp_path / "c.json")])
    table = json.loads(open(path).read())["table"]
    assert set(result["claims"]["sumo"]) == set(table)
    for scene, c in result["claims"]["sumo"].items():
        for pair, h in c["half"].items():
            cqr, other = pair.split(" vs ")
            if h["verdict"] == "missing":
                assert cqr not in table[scene] or other not in table[scene]
            elif table[scene][other]["summary"]["sumo"]["collision_pct"] > 0:
                assert h["ratio"] == pytest.approx(table[scene][cqr]["summary"]["sumo"]["collision_pct"]
                                                   / table[scene][other]["summary"]["sumo"]["collision_pct"])


@pytest.mark.parametrize("args, message", [
    (["--jax", "none", "--sumo", "none"], "leave no table"),
    (["--jax", "MISSING", "--sumo", "none"], "run python -m benchmarks.table1 first"),
    (["--jax", "none", "--sumo", "MISSING"], "run python -m benchmarks.eval_sumo first"),
    (["--jax", "LIST", "--sumo", "none"], "is not a JAX table"),
    (["--jax", "ROWLESS", "--sumo", "none"], "pedestrian_crossing/sac has no collision_pct_ci95"),
])
def test_bad_input_exits_2_with_what_to_do(tmp_path, args, message):
    (tmp_path / "list.json").write_text("[1, 2]")
    rowless = jax_table(ROWS)
    del rowless["results"]["pedestrian_crossing"]["sac"]["summary"]["collision_pct_ci95"]
    (tmp_path / "rowless.json").write_text(json.dumps(rowless))
    files = {"MISSING": "missing.json", "LIST": "list.json", "ROWLESS": "rowless.json"}
    args = [str(tmp_path / files[a]) if a in files else a for a in args]
    proc = subprocess.run([sys.executable, "-m", "benchmarks.claims", *args, "--out", str(tmp_path / "c.json")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and message in proc.stderr
    assert not (tmp_path / "c.json").exists()
