"""The paper's evaluation metrics as pure functions of an episode log (numpy).

A log holds per-step arrays (T, B) for B envs over T steps, in time order: reward, done,
collision, success, truncated, speed (m/s) and accel (m/s^2). An episode is *completed* when it
ends inside the log (collision, end of road, or the time limit); the unfinished tail of each env
is left out of the episode metrics, and its steps still count for v_bar and a5.

- r_bar: mean undiscounted return of completed episodes;
- collision_pct: % of completed episodes that end in a collision;
- success_pct: % that reach the end of the road;
- v_bar: mean speed over all steps (m/s);
- a5: 5th percentile of the per-step acceleration (m/s^2), over all steps.

Over seeds (`over_seeds`): the mean of each metric and its 95% stratified-bootstrap interval
(`rliable`), the interval the study's tables report (`seed_summary`: a row of one seed is that
seed's own summary).
"""
from __future__ import annotations

import math
import warnings

import numpy as np

Z95 = 1.959964


def episodes(log: dict) -> dict:
    """Completed episodes: arrays return, length, collision, success, truncated (n,)."""
    reward, done = np.asarray(log["reward"], np.float64), np.asarray(log["done"], bool)
    out = {k: [] for k in ("return", "length", "collision", "success", "truncated")}
    for b in range(reward.shape[1]):
        start = 0
        for t in np.flatnonzero(done[:, b]):
            out["return"].append(reward[start:t + 1, b].sum())
            out["length"].append(t + 1 - start)
            for k in ("collision", "success", "truncated"):
                out[k].append(bool(log[k][t, b]))
            start = t + 1
    return {k: np.asarray(v) for k, v in out.items()}


def mean_ci(x) -> tuple:
    """(mean, half-width of the normal 95% interval); (nan, nan) for no data."""
    x = np.asarray(x, np.float64)
    if x.size == 0:
        return math.nan, math.nan
    half = Z95 * x.std(ddof=1) / math.sqrt(x.size) if x.size > 1 else math.nan
    return float(x.mean()), float(half)


def wilson_ci(successes: int, n: int) -> tuple:
    """The 95% Wilson interval (low, high) of a proportion, in %."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    denom = 1 + Z95 ** 2 / n
    centre = (p + Z95 ** 2 / (2 * n)) / denom
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95 ** 2 / (4 * n * n)) / denom
    return 100 * (centre - half), 100 * (centre + half)


def summarise(log: dict) -> dict:
    """The metrics of one log, with 95% intervals over its episodes."""
    ep = episodes(log)
    n = int(ep["return"].size)
    r_bar, r_half = mean_ci(ep["return"])
    coll, succ = int(ep["collision"].sum()), int(ep["success"].sum())
    speed = np.asarray(log["speed"], np.float64).ravel()
    accel = np.asarray(log["accel"], np.float64).ravel()
    return {
        "episodes": n,
        "steps": int(speed.size),
        "r_bar": r_bar, "r_bar_ci95": r_half,
        "collision_pct": 100 * coll / n if n else math.nan,
        "collision_pct_ci95": wilson_ci(coll, n),
        "success_pct": 100 * succ / n if n else math.nan,
        "v_bar": float(speed.mean()) if speed.size else math.nan,
        "a5": float(np.percentile(accel, 5)) if accel.size else math.nan,
    }


SEED_METRICS = ("r_bar", "collision_pct", "success_pct", "v_bar", "a5")


def bootstrap_ci(per_seed, reps: int = 10_000) -> tuple:
    """The 95% stratified-bootstrap interval (rliable, percentile method) of the mean over seeds.

    per_seed: (n_seeds, n_metrics); each metric is one stratum, so each gets the marginal
    interval of its own mean. Returns (low (n_metrics,), high (n_metrics,)), nan below 2 seeds.
    The resampling is seeded (RandomState(0)): the same numbers give the same interval.
    """
    x = np.asarray(per_seed, np.float64)
    if x.shape[0] < 2:
        return np.full(x.shape[1], np.nan), np.full(x.shape[1], np.nan)
    from rliable import library as rly  # imported here: arch/statsmodels take ~1 s to load
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # arch's RandomState deprecation notice
        _, ci = rly.get_interval_estimates({"x": x}, lambda s: s.mean(axis=0), reps=reps,
                                           random_state=np.random.RandomState(0))
    return ci["x"][0], ci["x"][1]


def over_seeds(per_seed: list[dict]) -> dict:
    """Mean of each metric over seeds' summaries, with its 95% interval over seeds
    (`bootstrap_ci`) as KEY_seeds_ci95 = (low, high); a seed with a nan metric is left out."""
    out = {}
    for key in SEED_METRICS:
        values = np.array([s[key] for s in per_seed if not math.isnan(s[key])], np.float64)
        out[key] = float(values.mean()) if values.size else math.nan
        lo, hi = bootstrap_ci(values[:, None])
        out[key + "_seeds_ci95"] = (float(lo[0]), float(hi[0]))
    out["episodes"] = sum(s["episodes"] for s in per_seed)
    out["steps"] = sum(s["steps"] for s in per_seed)
    out["seeds"] = len(per_seed)
    return out


def seed_summary(per_seed: list[dict]) -> dict:
    """A row of a table: `over_seeds` for two or more seeds' summaries; for one seed, a copy of
    its own summary (whose intervals are over its episodes)."""
    if not per_seed:
        raise ValueError("no seed's summary to summarise: evaluate at least one seed")
    return over_seeds(per_seed) if len(per_seed) > 1 else dict(per_seed[0])
