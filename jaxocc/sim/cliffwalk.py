"""The paper's cliff walk (its Figure 2): Sutton and Barto's gridworld with a down-slip.

A grid of `rows` x `cols` cells; the start S is the bottom-left cell, the goal G the bottom-right,
and the cells between them on the bottom row are the cliff. Each step costs -1; stepping onto the
cliff gives `cliff_reward` and ends the episode; reaching G ends it. Every action (up, down, left,
right) is replaced by a move down with probability `slip`. The observation is the one-hot cell.

Path 1 runs along the cliff (the row just above it); path 2 keeps at least a row of margin.
A gymnax environment like the driving scenes; batch with jax.vmap.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jaxocc.sim.gymnax_base import spaces

from jaxocc.checks import FINITE, POSITIVE_INT, PROBABILITY, check_fields
from jaxocc.sim.environment import Environment

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
_MOVES = jnp.array([[-1, 0], [1, 0], [0, -1], [0, 1]])


@struct.dataclass
class CliffParams:
    rows: int = struct.field(pytree_node=False, default=4)
    cols: int = struct.field(pytree_node=False, default=8)
    slip: float = 0.1  # probability that an action is replaced by a move down
    cliff_reward: float = -20.0
    max_steps: int = 100  # time limit, a truncation


@struct.dataclass
class CliffState:
    row: jnp.ndarray
    col: jnp.ndarray
    t: jnp.ndarray


class CliffWalk(Environment):
    """The cliff walk as a gymnax environment (`jaxocc.sim.environment`)."""

    @property
    def default_params(self) -> CliffParams:
        return CliffParams()

    @property
    def num_actions(self) -> int:
        return 4

    def obs(self, state: CliffState, params: CliffParams):
        return jax.nn.one_hot(state.row * params.cols + state.col, params.rows * params.cols)

    def observation_space(self, params: CliffParams) -> spaces.Box:
        """The one-hot cell (rows * cols,)."""
        return spaces.Box(0.0, 1.0, (params.rows * params.cols,), jnp.float32)

    def action_space(self, params: CliffParams) -> spaces.Discrete:
        """UP, DOWN, LEFT, RIGHT."""
        return spaces.Discrete(4)

    def check_params(self, params: CliffParams) -> CliffParams:
        """`params`, or ValueError naming a field out of its range (traced values pass)."""
        if params.rows < 2 or params.cols < 3:
            raise ValueError(f"the cliff walk needs at least 2 rows and 3 columns, got {params.rows} x {params.cols}")
        return check_fields(params, dict(slip=PROBABILITY, cliff_reward=FINITE, max_steps=POSITIVE_INT))

    def initial_state(self, key, params: CliffParams) -> CliffState:
        del key
        return CliffState(row=jnp.int32(params.rows - 1), col=jnp.int32(0), t=jnp.int32(0))

    def observe(self, state: CliffState, params: CliffParams, first=False):
        del first
        return self.obs(state, params), state

    def transition(self, key, state: CliffState, action, params: CliffParams):
        slipped = jax.random.uniform(key) < params.slip
        move = _MOVES[jnp.where(slipped, DOWN, action)]
        row = jnp.clip(state.row + move[0], 0, params.rows - 1)
        col = jnp.clip(state.col + move[1], 0, params.cols - 1)
        bottom = row == params.rows - 1
        cliff = bottom & (col > 0) & (col < params.cols - 1)
        goal = bottom & (col == params.cols - 1)
        terminated = cliff | goal
        t = state.t + 1
        truncated = (t >= params.max_steps) & ~terminated
        reward = jnp.where(cliff, params.cliff_reward, -1.0)
        new = CliffState(row=row, col=col, t=t)
        info = {"terminated": terminated, "truncated": truncated, "collision": cliff, "success": goal}
        return new, reward, terminated, info

    def greedy_path(self, choose, params: CliffParams, max_len: int = 50):
        """Cells [(row, col), ...] visited from S by the deterministic policy choose(obs) -> action,
        without slips, until the episode ends."""
        _, state = self.reset(jax.random.PRNGKey(0), params)
        path = [(int(state.row), int(state.col))]
        no_slip = params.replace(slip=0.0)
        for _ in range(max_len):
            action = int(choose(self.obs(state, params)))
            _, state, _, terminated, _ = self.step_env(jax.random.PRNGKey(0), state, action, no_slip)
            path.append((int(state.row), int(state.col)))
            if bool(terminated) or bool(self.is_truncated(state, params)):
                break
        return path


def path_kind(path, params: CliffParams) -> int:
    """1 if the path runs along the cliff (the row just above it), 2 if it keeps at least a row of
    margin, 0 if it does not reach the goal."""
    if path[-1] != (params.rows - 1, params.cols - 1):
        return 0
    edge = params.rows - 2
    return 1 if any(r == edge and 0 < c < params.cols - 1 for r, c in path) else 2


def optimal_values(params: CliffParams, gamma: float = 1.0, iters: int = 500):
    """Value iteration (numpy): the mean-optimal Q (rows, cols, 4) of the cliff walk, the ground
    truth for the mean-valued agents. Terminal cells have value 0."""
    rows, cols, p = params.rows, params.cols, float(params.slip)
    moves = np.asarray(_MOVES)
    v = np.zeros((rows, cols))
    q = np.zeros((rows, cols, 4))
    for _ in range(iters):
        for r in range(rows):
            for c in range(cols):
                if r == rows - 1 and c > 0:
                    continue  # cliff or goal: terminal
                for a in range(4):
                    total = 0.0
                    for move, prob in ((moves[a], 1.0 - p), (moves[DOWN], p)):
                        r2 = min(max(r + move[0], 0), rows - 1)
                        c2 = min(max(c + move[1], 0), cols - 1)
                        end = r2 == rows - 1 and c2 > 0
                        cliff = end and c2 < cols - 1
                        reward = float(params.cliff_reward) if cliff else -1.0
                        total += prob * (reward + (0.0 if end else gamma * v[r2, c2]))
                    q[r, c, a] = total
        v = q.max(-1)
        v[rows - 1, 1:] = 0.0
    return q
