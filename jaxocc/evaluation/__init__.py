"""Evaluation: the paper's metrics, policy evaluation, Table 1, the differentiable ablations and the demo."""
