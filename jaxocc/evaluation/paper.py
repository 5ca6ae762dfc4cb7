"""The paper's Table 1 numbers, for `jaxocc.evaluation.table` to show beside ours.

PAPER[name][metric] is (curved road, pedestrian crossing): the scenes in name order,
`tuple(sorted(jaxocc.sim.scenes.SCENES))`; None where the paper gives none. Metrics as in
`jaxocc.evaluation.metrics`: r_bar (mean return), collision_pct (%), v_bar (m/s), a5 (5th
percentile of the acceleration, m/s^2).
"""

PAPER = {
    "sac": {"r_bar": (133.12, 75.86), "collision_pct": (37.56, 17.19), "v_bar": (9.90, 9.25), "a5": (-2.47, -3.08)},
    "qr-sac": {"r_bar": (110.73, 83.43), "collision_pct": (26.05, 17.81), "v_bar": (8.36, 9.11), "a5": (-3.50, -2.87)},
    "cqr-sac-pi": {"r_bar": (121.6, 103.01), "collision_pct": (3.71, 6.38), "v_bar": (4.15, 7.03), "a5": (-2.21, -1.83)},
    "cqr-sac-tau": {"r_bar": (164.88, 109.93), "collision_pct": (49.23, 41.96), "v_bar": (11.01, 9.81), "a5": (-1.19, 0.0)},
    "dqn": {"r_bar": (141.91, 102.50), "collision_pct": (38.66, 24.29), "v_bar": (10.52, 8.13), "a5": (-4.0, -2.0)},
    "qr-dqn": {"r_bar": (128.53, 105.24), "collision_pct": (20.26, 16.7), "v_bar": (8.04, 7.46), "a5": (-4.0, -2.0)},
    "cqr-dqn-pi": {"r_bar": (35.75, 104.97), "collision_pct": (14.47, 10.1), "v_bar": (2.26, 5.68), "a5": (-2.0, -2.0)},
    "cqr-dqn-tau": {"r_bar": (23.81, 21.01), "collision_pct": (38.23, None), "v_bar": (0.94, 0.0), "a5": (0.0, 0.0)},
    "fixed": {"r_bar": (147.59, 114.18), "collision_pct": (50.47, 45.31), "v_bar": (14.54, 9.51), "a5": (0.64, 0.17)},
    "naive": {"r_bar": (140.84, 116.95), "collision_pct": (26.92, 27.25), "v_bar": (8.81, 8.28), "a5": (-2.66, -1.96)},
    "aware": {"r_bar": (134.79, 100.51), "collision_pct": (0.0, 4.03), "v_bar": (7.26, 6.04), "a5": (-3.07, -3.43)},
}
