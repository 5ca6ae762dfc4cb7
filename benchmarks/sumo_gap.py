"""Where do SUMO and JAX disagree, episode by episode? The paired episodes of an eval_sumo run.

    python -m benchmarks.sumo_gap [--records benchmarks/results/sumo/episodes.jsonl]
        [--names dqn qr-dqn ...] [--scenes pedestrian_crossing ...] [--out RECORDS_DIR/sumo_gap.json]

Reads the SUMO episodes `benchmarks.eval_sumo` wrote, replays each group (one policy file, scene,
difficulty and scene seed) in the JAX simulator as eval_sumo does, and lists every episode whose
outcome differs (a collision in one simulator only). Each is put in one of two classes by the
ego's drive (speed and lateral offset at the end of each 1 s step), compared up to the first collision:
- "same drive": the ego's speeds agree (within 0.05 m/s) and its lateral offsets (within
  0.05 m) up to the step where one of them collided, so the ego did the same and the other road
  user did not (a pedestrian's walk);
- "drove apart at step k": they first differ at step k, before either collided: the policy saw a
  different scene there (its observation differed) and acted differently.
Records written before eval_sumo recorded lateral offsets (`offsets`) are compared by speed only
(`offsets_compared` says which).
Per group it prints the counts and the mismatched episodes, and writes them all to --out (JSON).
A third column replays the same episodes in JAX with the pedestrians' variety on (the training
params', `Env.training_params`: the same scenes, the pedestrians' start times and stripes varied):
the gap of the same policy against a varied JAX walk (`jax_variety_collisions`,
`gap_vs_variety_points` = SUMO - that, in points), beside the paired gap (`gap_points`).
A group whose policy file is missing or has changed since (its SHA-256 differs), or whose
records were made by another simulator, harness or SUMO version (their fingerprint is not this
code's, `sumo_bridge.evaluation.fingerprint`), is not replayed: it is reported as skipped, with
the reason. A records file with a line that is not a record is refused (exit 2, its line number).
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys
from collections import defaultdict

import numpy as np

from jaxocc.agents.planners import PLANNERS
from jaxocc.evaluation.table import file_digest
from jaxocc.files import atomic_write, check_writable
from jaxocc.sim.scenes import SCENES
from sumo_bridge.evaluation import Episode, fingerprint, jax_episodes, read_records, record_key


DEFAULT_RECORDS = pathlib.Path("benchmarks/results/sumo/episodes.jsonl")
SPEED_TOL = 0.05  # m/s: speeds closer than this are the same drive
OFFSET_TOL = 0.05  # m: lateral offsets closer than this are the same drive


def compare(sumo: dict, jax: dict) -> dict | None:
    """One paired episode (two records of the same scene): None where both end alike, else how
    they differ. The drives are compared by speed and, where both records have them, lateral
    offset, up to the first collision."""
    if sumo["collision"] == jax["collision"]:
        return None
    crash = min(sumo["length"] if sumo["collision"] else np.inf, jax["length"] if jax["collision"] else np.inf)
    n = int(min(crash, len(sumo["speeds"]), len(jax["speeds"])))
    differ = np.abs(np.subtract(sumo["speeds"][:n], jax["speeds"][:n])) > SPEED_TOL
    offsets = "offsets" in sumo and "offsets" in jax
    if offsets:
        differ |= np.abs(np.subtract(sumo["offsets"][:n], jax["offsets"][:n])) > OFFSET_TOL
    apart = np.flatnonzero(differ)
    first = int(apart[0]) if apart.size else None
    return {"episode": sumo["episode"], "collided_in": "sumo" if sumo["collision"] else "jax",
            "sumo_length": sumo["length"], "jax_length": jax["length"],
            "kind": "same drive" if first is None else "drove apart", "apart_at_step": first,
            "offsets_compared": offsets,
            **{f"{side}_{k}": [round(x, 2) for x in rec[k]] for side, rec in (("sumo", sumo), ("jax", jax))
               for k in ("speeds", "offsets") if k in rec}}


def unique_records(records: list) -> tuple[list, int]:
    """(the records with each episode once, the number of repeats left out): a file of two runs
    joined (or written before the output folder's lock) can hold an episode twice; the first is kept."""
    seen, out = set(), []
    for r in records:
        key = record_key(r)
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out, len(records) - len(out)


def groups(records: list, names=None, scenes=None) -> dict:
    """Records grouped by (name, policy, sha256, scene, difficulty, scene seed, fingerprint),
    sorted by episode."""
    out = defaultdict(list)
    for r in records:
        if (names and r["name"] not in names) or (scenes and r["scene"] not in scenes):
            continue
        key = record_key(r)
        out[key[:6] + key[7:]].append(r)  # the key without the episode
    return {k: sorted(v, key=lambda r: r["episode"]) for k, v in sorted(out.items())}


def skip_reason(policy: str, digest: str, scene: str, difficulty: int, made_by: str) -> str | None:
    """Why a group cannot be replayed (None: it can): its policy file is gone or changed, or the
    simulator, harness or SUMO that made it is not the one here (its fingerprint differs), so a
    replay here would measure a gap that no one simulator pair produced."""
    if made_by != fingerprint(scene, difficulty):
        return (f"made by another simulator, harness or SUMO version (fingerprint {made_by or 'none'}, here "
                f"{fingerprint(scene, difficulty)}): rerun python -m benchmarks.eval_sumo for these episodes")
    if policy in PLANNERS:
        return None
    path = pathlib.Path(policy)
    if not path.is_file():
        return f"policy file {policy} is missing"
    if digest and file_digest(path) != digest:
        return f"policy file {policy} has changed since these SUMO episodes (SHA-256 differs)"
    return None


def analyse(key: tuple, recs: list) -> dict:
    name, policy, digest, scene, difficulty, seed, made_by = key
    row = {"name": name, "policy": policy, "scene": scene, "difficulty": difficulty, "scene_seed": seed,
           "episodes": len(recs)}
    reason = skip_reason(policy, digest, scene, difficulty, made_by)
    if reason:
        return {**row, "skipped": reason}
    eps = [Episode(name, policy, scene, difficulty, seed, r["episode"], digest, made_by) for r in recs]
    replayed = jax_episodes(eps)
    varied = jax_episodes(eps, variety=True)
    diffs = [d for d in (compare(s, j) for s, j in zip(recs, replayed)) if d is not None]
    n, sumo_c = len(recs), sum(r["collision"] for r in recs)
    jax_c, var_c = sum(r["collision"] for r in replayed), sum(r["collision"] for r in varied)
    return {**row, "sumo_collisions": sumo_c, "jax_collisions": jax_c, "jax_variety_collisions": var_c,
            "gap_points": 100.0 * (sumo_c - jax_c) / n, "gap_vs_variety_points": 100.0 * (sumo_c - var_c) / n,
            "both_collided": sum(s["collision"] and j["collision"] for s, j in zip(recs, replayed)),
            "sumo_only": sum(d["collided_in"] == "sumo" for d in diffs),
            "jax_only": sum(d["collided_in"] == "jax" for d in diffs),
            "same_drive": sum(d["kind"] == "same drive" for d in diffs),
            "drove_apart": sum(d["kind"] == "drove apart" for d in diffs), "mismatches": diffs}


def main(argv=None):
    parser = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=pathlib.Path, default=DEFAULT_RECORDS, help="an eval_sumo episodes.jsonl")
    parser.add_argument("--names", nargs="+", default=None, help="only these policies (eval_sumo's names)")
    parser.add_argument("--scenes", nargs="+", default=None, help=f"of: {', '.join(SCENES)}")
    parser.add_argument("--out", type=pathlib.Path, default=None, help="a JSON file or a folder for sumo_gap.json (default: sumo_gap.json beside --records)")
    args = parser.parse_args(argv)
    out = args.out or args.records.parent / "sumo_gap.json"
    if out.is_dir():  # a folder: the JSON goes into it under its default name
        out = out / "sumo_gap.json"
    try:
        if not args.records.is_file():
            raise ValueError(f"no records at {args.records}: run python -m benchmarks.eval_sumo first (its --out)")
        bad = sorted(set(args.scenes or ()) - set(SCENES))
        if bad:
            raise ValueError(f"unknown scene {bad[0]!r}; valid scenes: {', '.join(SCENES)}")
        check_writable(out.parent)
        records, repeats = unique_records(read_records(args.records))
        if repeats:
            print(f"note: {args.records} holds {repeats} record(s) of an episode already in it (the same policy, "
                  "scene, seed and episode): each episode is counted once", file=sys.stderr)
        found = groups(records, args.names, args.scenes)
        if not found:
            raise ValueError(f"no episodes in {args.records} match --names {args.names} --scenes {args.scenes}")
    except ValueError as e:  # RecordsError among them
        parser.exit(2, f"error: {e}\n")
    rows = []
    for key, recs in found.items():
        row = analyse(key, recs)
        rows.append(row)
        atomic_write(out, json.dumps({"records": str(args.records), "groups": rows}, indent=1))
        head = f"{row['name']} ({row['policy']}) {row['scene']}, {row['episodes']} episodes"
        if "skipped" in row:
            print(f"{head}: skipped, {row['skipped']}")
            continue
        print(f"{head}: collisions SUMO {row['sumo_collisions']}, JAX {row['jax_collisions']} (gap "
              f"{row['gap_points']:+.1f} points), JAX with the variety {row['jax_variety_collisions']} (gap "
              f"{row['gap_vs_variety_points']:+.1f}), both "
              f"{row['both_collided']}; in SUMO only {row['sumo_only']}, in JAX only {row['jax_only']} "
              f"(same drive {row['same_drive']}, drove apart {row['drove_apart']})")
        for d in row["mismatches"]:
            where = "same drive" if d["apart_at_step"] is None else f"drove apart at step {d['apart_at_step']}"
            step = d["apart_at_step"] if d["apart_at_step"] is not None else min(d["sumo_length"], d["jax_length"]) - 1
            lo = max(0, step - 1)
            trace = "; ".join(f"{k} SUMO {d[f'sumo_{k}'][lo:step + 3]}, JAX {d[f'jax_{k}'][lo:step + 3]}"
                              for k in ("speeds", "offsets") if f"sumo_{k}" in d and f"jax_{k}" in d)
            print(f"  episode {d['episode']}: collided in {d['collided_in']} only ({where}); from step {lo}: {trace}")
    print(f"wrote {out}")
    return rows


if __name__ == "__main__":
    main()
