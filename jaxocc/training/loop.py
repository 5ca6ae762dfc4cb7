"""The off-policy training loop shared by both agent families, compiled end to end.

PureJaxRL style: `num_envs` auto-reset envs act through the agent's exploration policy, the
transitions go to a replay buffer inside jit, and each vector step then makes `updates_per_step`
agent updates on uniform minibatches, once `learning_starts` env steps have been collected.
`train_chunk` runs `chunk` vector steps in one `lax.scan`; the Python loop between chunks
(`jaxocc.train`) only logs and checkpoints. Seeds are a `jax.vmap` of `init` and `train_chunk`.

The curriculum raises the env's difficulty by one level every `curriculum_period` env steps
(per seed), from the env params' difficulty up to 5; the paper's schedule is 1 + steps // 50k.

An agent (jaxocc.agents.dqn.DQN, jaxocc.agents.sac.SAC) provides:

    init(key, obs) -> agent state (a pytree; obs is a batch of observations)
    explore(state, obs, key, env_steps) -> actions (num_envs, ...) as stored in the buffer
    env_action(actions) -> the env's actions
    example_action() -> one stored action (shape and dtype)
    act(policy params, obs) -> the deterministic env action; policy_params(state) -> those params
    update(state, batch, key) -> (state, loss)
"""
from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from jaxocc.checks import NON_NEGATIVE_INT, POSITIVE_INT, PROBABILITY, check_fields
from jaxocc.training import buffer as replay
from jaxocc.sim.scenes import N_DIFFICULTIES

_UINT8_MAX = 255


@struct.dataclass
class LoopConfig:
    """Collection and replay settings (all static)."""

    num_envs: int = struct.field(pytree_node=False, default=16)
    batch_size: int = struct.field(pytree_node=False, default=64)
    buffer_size: int = struct.field(pytree_node=False, default=50_000)  # transitions
    learning_starts: int = struct.field(pytree_node=False, default=1_000)  # env steps
    # Per vector step: 16 at the default 16 envs, one update per env step (a driving scene's run
    # starts from 4, `jaxocc.training.config.DRIVING_LOOP`).
    updates_per_step: int = struct.field(pytree_node=False, default=16)
    # Observations are stored as uint8 round(obs / obs_quantum) (4x smaller); 0 stores float32.
    obs_quantum: float = struct.field(pytree_node=False, default=0.0)
    curriculum_period: int = struct.field(pytree_node=False, default=0)  # env steps; 0: fixed

    def validate(self) -> "LoopConfig":
        """Raise ValueError naming a setting out of its range (`LOOP_RANGES`); return self."""
        check_fields(self, LOOP_RANGES)
        for name in ("batch_size", "num_envs"):
            if getattr(self, name) > self.buffer_size:
                raise ValueError(f"{name} {getattr(self, name)} is larger than the buffer (buffer_size "
                                 f"{self.buffer_size}): raise buffer_size or lower {name}")
        return self


# The range of each LoopConfig field (an obs_quantum of 0 stores float32 observations).
LOOP_RANGES = dict(num_envs=POSITIVE_INT, batch_size=POSITIVE_INT, buffer_size=POSITIVE_INT,
                   learning_starts=NON_NEGATIVE_INT, updates_per_step=POSITIVE_INT, obs_quantum=PROBABILITY,
                   curriculum_period=NON_NEGATIVE_INT)


def split_settings(settings: dict):
    """Split a flat dict of settings into (LoopConfig fields, the rest: the agent's)."""
    fields = LoopConfig.__dataclass_fields__
    return ({k: v for k, v in settings.items() if k in fields},
            {k: v for k, v in settings.items() if k not in fields})


class TrainState(NamedTuple):
    agent: Any
    buffer: replay.Buffer
    env_state: Any
    obs: jnp.ndarray
    key: jnp.ndarray
    env_steps: jnp.ndarray  # int32, env steps taken (all envs)
    episode_return: jnp.ndarray  # (num_envs,) running undiscounted return


class Loop:
    """Training of `agent` on `env` (a `jaxocc.sim.environment.Environment`: its step auto-resets) with `env_params`."""

    def __init__(self, env, env_params, agent, cfg: LoopConfig):
        self.cfg = cfg.validate()
        self.env = env
        self.env_params = env.check_params(env_params)
        self.agent = agent

    def params_at(self, env_steps):
        """The env params after `env_steps` env steps: the curriculum's difficulty."""
        period = self.cfg.curriculum_period
        if period == 0:
            return self.env_params
        level = self.env_params.difficulty + env_steps // period
        return self.env_params.replace(difficulty=jnp.minimum(level, N_DIFFICULTIES))

    # ---------------------------------------------------------------- storage
    def encode(self, obs):
        q = self.cfg.obs_quantum
        if q == 0:
            return obs
        return jnp.clip(jnp.round(obs / q), 0, _UINT8_MAX).astype(jnp.uint8)

    def decode(self, stored):
        q = self.cfg.obs_quantum
        return stored if q == 0 else stored.astype(jnp.float32) * q

    # ---------------------------------------------------------------- loop
    def init(self, key) -> TrainState:
        cfg = self.cfg
        k_agent, k_env, key = jax.random.split(key, 3)
        obs, env_state = jax.vmap(self.env.reset, in_axes=(0, None))(
            jax.random.split(k_env, cfg.num_envs), self.params_at(0)
        )
        stored = self.encode(obs[0])
        example = {
            "obs": stored, "next_obs": stored, "action": self.agent.example_action(),
            "reward": jnp.float32(0.0), "terminated": jnp.bool_(False),
        }
        return TrainState(
            agent=self.agent.init(k_agent, obs[:1]),
            buffer=replay.init(example, cfg.buffer_size), env_state=env_state, obs=obs, key=key,
            env_steps=jnp.int32(0), episode_return=jnp.zeros(cfg.num_envs),
        )

    def _vector_step(self, ts: TrainState, _):
        cfg = self.cfg
        key, k_act, k_env, k_update = jax.random.split(ts.key, 4)
        n = cfg.num_envs
        action = self.agent.explore(ts.agent, ts.obs, k_act, ts.env_steps)
        params = self.params_at(ts.env_steps)
        obs, env_state, reward, terminated, truncated, info = jax.vmap(self.env.step, in_axes=(0, 0, 0, None))(
            jax.random.split(k_env, n), ts.env_state, self.agent.env_action(action), params
        )
        buffer = replay.add(ts.buffer, {
            "obs": self.encode(ts.obs), "next_obs": self.encode(info["final_observation"]), "action": action,
            "reward": reward, "terminated": terminated,
        })
        env_steps = ts.env_steps + n
        ret = ts.episode_return + reward

        def update(agent_state, k):
            k_sample, k_agent = jax.random.split(k)
            batch = replay.sample(buffer, k_sample, cfg.batch_size)
            batch = dict(batch, obs=self.decode(batch["obs"]), next_obs=self.decode(batch["next_obs"]))
            return self.agent.update(agent_state, batch, k_agent)

        def learn(agent_state):
            return jax.lax.scan(update, agent_state, jax.random.split(k_update, cfg.updates_per_step))

        def wait(agent_state):
            return agent_state, jnp.zeros(cfg.updates_per_step)

        agent_state, loss = jax.lax.cond(env_steps >= cfg.learning_starts, learn, wait, ts.agent)
        done = terminated | truncated
        metrics = {
            "episodes": jnp.sum(done),
            "return_sum": jnp.sum(jnp.where(done, ret, 0.0)),
            "collisions": jnp.sum(info["collision"]),
            "speed_sum": jnp.sum(info.get("speed", jnp.zeros(n))),
            "loss_sum": jnp.sum(loss),
            "loss_finite": jnp.all(jnp.isfinite(loss)),
            "difficulty": jnp.asarray(getattr(params, "difficulty", 0), jnp.int32),
        }
        ts = TrainState(
            agent=agent_state, buffer=buffer, env_state=env_state, obs=obs, key=key,
            env_steps=env_steps, episode_return=jnp.where(done, 0.0, ret),
        )
        return ts, metrics

    def train_chunk(self, ts: TrainState, chunk: int):
        """`chunk` vector steps in one lax.scan: (ts, metrics of the chunk).

        Metrics: episodes ended, the sum of their returns, collisions, the sum of speeds over all
        env steps, the sum of update losses, whether every loss was finite, and the difficulty
        at the chunk's end."""
        ts, m = jax.lax.scan(self._vector_step, ts, None, length=chunk)
        summed = {k: jnp.sum(v) for k, v in m.items() if k not in ("loss_finite", "difficulty")}
        return ts, dict(summed, loss_finite=jnp.all(m["loss_finite"]), difficulty=m["difficulty"][-1])
