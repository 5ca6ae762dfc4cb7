"""Differentiable ablations: named scene parameters, and the smooth return of a rollout.

    env = jaxocc.make("pedestrian_crossing")
    params = env.make_params(difficulty=5, smooth=True, temperature=0.2)
    values = default_values(params)                         # {"occluder_gap": 0.3, ...}
    f = lambda v: smooth_return(env, with_values(params, v), key, act, steps=12)[0]
    grads = jax.grad(f)(values)                             # d(return) / d(each parameter)

A scene parameter is one continuous number of the `SceneLayout`: the occluder's gap to the road
and the barrier's gap at the params' difficulty, the curve radius, and the centres of the
pedestrians' speed, spawn-time and spawn-depth ranges (each range keeps its width: the episode's
pedestrians are drawn around the centre as before, so one key gives one set of draws that the
centre shifts). `PARAMETERS` gives each one's valid range; `project` clips values into it.

The smooth return of a rollout of fixed length is sum_t gamma^t alive_t r_t, where alive_t is the
probability of no collision before step t (alive_{t+1} = alive_t (1 - p_collision_t)) and r_t the
step's expected reward; reaching the end of the road or the time limit ends it (a hard mask).
The survival is the probability that the episode ends without a collision.
"""
from __future__ import annotations

from typing import Dict

import jax
import jax.numpy as jnp
import optax

from jaxocc.sim import observation

# name -> (scenes it applies to, valid range)
PARAMETERS = {
    "occluder_gap": (("pedestrian_crossing",), (0.3, 4.0)),  # m, right road edge to the occluder
    "ped_speed": (("pedestrian_crossing",), (1.0, 2.5)),  # m/s, centre of the range (width 1)
    "ped_spawn_time": (("pedestrian_crossing",), (4.0, 8.0)),  # s, centre of the range (width 8; its start >= 0, as SUMO departs)
    "ped_spawn_depth": (("pedestrian_crossing",), (1.25, 3.0)),  # m behind the occluder, centre (width 2.5)
    "barrier_gap": (("curved_road",), (0.5, 6.0)),  # m, inner road edge to the barrier
    "curve_radius": (("curved_road",), (50.0, 120.0)),  # m, of the ego lane's centre line (the road and its SUMO lead-in, run-out within one turn)
}


def names(scene: str) -> tuple:
    """The scene parameters of `scene`."""
    return tuple(n for n, (scenes, _) in PARAMETERS.items() if scene in scenes)


def _difficulty(params) -> int:
    d = params.difficulty
    if isinstance(d, jax.core.Tracer):
        raise ValueError("scene parameters need a concrete difficulty")
    return int(d)


def default_values(params) -> Dict[str, jnp.ndarray]:
    """The default scene's values: the difficulty's gaps, the layout's radius, mid-range otherwise."""
    lay, d = params.layout, _difficulty(params)
    mid = lambda r: 0.5 * (r[0] + r[1])  # noqa: E731
    values = {"curve_radius": lay.road.curve_radius}
    if lay.occluder is not None:
        values["occluder_gap"] = lay.occluder.gap[d - 1]
    if lay.pedestrians is not None:
        peds = lay.pedestrians
        values.update(ped_speed=mid(peds.speed_range), ped_spawn_time=mid(peds.spawn_time_range),
                      ped_spawn_depth=mid(peds.spawn_depth_range))
    if lay.barrier is not None:
        values["barrier_gap"] = lay.barrier.gap[d - 1]
    return {n: jnp.asarray(values[n], jnp.float32) for n in names(lay.name)}


def project(values: Dict[str, jnp.ndarray]) -> Dict[str, jnp.ndarray]:
    """The values clipped into their valid ranges; an unknown name raises ValueError."""
    out = {}
    for name, value in values.items():
        if name not in PARAMETERS:
            raise ValueError(f"unknown scene parameter {name!r}; valid: {', '.join(PARAMETERS)}")
        lo, hi = PARAMETERS[name][1]
        out[name] = jnp.clip(value, lo, hi)
    return out


def with_values(params, values: Dict[str, jnp.ndarray]):
    """`params` with the scene parameters set (values may be traced); raises ValueError for a
    parameter of another scene or an unknown name."""
    lay, d = params.layout, _difficulty(params)
    valid = names(lay.name)
    for name in values:
        if name not in valid:
            raise ValueError(f"{name!r} is not a parameter of {lay.name!r}; valid: {', '.join(valid)}")

    def set_at(seq, value):
        return tuple(value if i == d - 1 else s for i, s in enumerate(seq))

    def centred(bounds, value):
        half = 0.5 * (bounds[1] - bounds[0])
        return (value - half, value + half)

    for name, value in values.items():
        if name == "occluder_gap":
            lay = lay.replace(occluder=lay.occluder.replace(gap=set_at(lay.occluder.gap, value)))
        elif name == "barrier_gap":
            lay = lay.replace(barrier=lay.barrier.replace(gap=set_at(lay.barrier.gap, value)))
        elif name == "curve_radius":
            lay = lay.replace(road=lay.road.replace(curve_radius=value))
        else:
            field = {"ped_speed": "speed_range", "ped_spawn_time": "spawn_time_range",
                     "ped_spawn_depth": "spawn_depth_range"}[name]
            peds = lay.pedestrians
            lay = lay.replace(pedestrians=peds.replace(**{field: centred(getattr(peds, field), value)}))
    return params.replace(layout=lay)


def smooth_return(env, params, key, policy, steps: int, gamma: float = 1.0, hard_obs: bool = False):
    """(return, survival) of a `steps`-step rollout from env.reset(key, params).

    `policy` is act(obs (size, size, 4)) -> (2,) or a fixed action sequence (steps, 2). The return
    is sum_t gamma^t alive_t r_t, and survival the probability of no collision in the episode
    (see the module doc). With the hard simulator (or the smooth mode at temperature 0) it is the
    hard return, cut at the episode's end. With hard_obs the policy reads the hard simulator's
    observation of the same states (for rule-based planners, whose thresholds expect its values;
    their gradient through the observation is zero either way).
    """
    obs, state = env.reset(key, params)
    actions = None if callable(policy) else jnp.asarray(policy, jnp.float32)
    if actions is not None and actions.shape != (steps, 2):
        raise ValueError(f"an action sequence must have shape ({steps}, 2), got {actions.shape}")
    xs = actions if actions is not None else jnp.zeros((steps, 2))
    hard = params.replace(smooth=False, temperature=0.0)

    def seen(obs, state, prev):
        if not hard_obs:
            return obs, prev
        now = jax.lax.stop_gradient(observation.perceive(state, hard))
        road = jax.lax.stop_gradient(observation.road_channel(state, hard))
        prev = now if prev is None else prev
        return jnp.stack([now, prev, road, obs[..., 3]], axis=-1), now

    def body(carry, a):
        obs, state, prev, running, survival, ret, discount = carry
        policy_obs, now = seen(obs, state, prev)
        action = policy(policy_obs) if actions is None else a
        obs, state, r, _, info = env.step_env(None, state, action, params)
        alive = running * survival  # P(the episode is still on at the start of this step)
        ret = ret + discount * alive * r
        survival = survival * (1.0 - running * info["collision_prob"])
        running = running * (1.0 - (info["success"] | info["truncated"]).astype(jnp.float32))
        return (obs, state, now, running, survival, ret, discount * gamma), None

    one, zero = jnp.ones((), jnp.float32), jnp.zeros((), jnp.float32)
    _, prev0 = seen(obs, state, None)
    (_, _, _, _, survival, ret, _), _ = jax.lax.scan(body, (obs, state, prev0, one, one, zero, one), xs)
    return ret, survival


def mean_return(env, params, keys, policy, steps: int, values=None, gamma: float = 1.0,
                hard_obs: bool = False):
    """(mean return, mean survival) of `smooth_return` over the episodes `keys` (K, 2) (or one
    key (2,)) with the scene parameters set to `values` (default: the scene's own)."""
    values = default_values(params) if values is None else values
    keys = jnp.asarray(keys).reshape(-1, 2)
    ret, surv = jax.vmap(lambda k: smooth_return(env, with_values(params, values), k, policy, steps, gamma,
                                                 hard_obs))(keys)
    return jnp.mean(ret), jnp.mean(surv)


def sensitivity_fn(env, params, keys, policy, steps: int, gamma: float = 1.0, hard_obs: bool = False):
    """A compiled f(values) -> ((mean return, mean survival), (d return / d values, d survival /
    d values)) over the episodes `keys` (K, 2) (or one key (2,)), one backward pass per call.

    `policy` is act(obs) or a fixed action sequence (steps, 2), as for `smooth_return`. The
    compiled program lives as long as f (no module-level cache holds it): call f twice to time
    the pass without the compile."""
    keys = jnp.asarray(keys)

    def f(v):
        return mean_return(env, params, keys, policy, steps, v, gamma, hard_obs)

    return jax.jit(lambda v: (f(v), jax.jacrev(f)(v)))


def sensitivity(env, params, keys, policy, steps: int, values=None, gamma: float = 1.0,
                hard_obs: bool = False):
    """(return, survival, d return / d values, d survival / d values) at `values` (default scene),
    means over the episodes `keys` (K, 2) (or one key (2,)): `sensitivity_fn` called once."""
    values = default_values(params) if values is None else values
    (ret, surv), (d_ret, d_surv) = sensitivity_fn(env, params, keys, policy, steps, gamma, hard_obs)(values)
    return ret, surv, d_ret, d_surv


def worst_case(env, params, key, policy, steps: int, names_: tuple | None = None, iters: int = 60,
               lr: float = 0.1, starts=None, hard_obs: bool = False):
    """Projected gradient descent on scene parameters to minimise the smooth survival.

    From each start (a dict of values; by default the default scene), takes `iters` Adam steps
    on the values in `names_` (default: all of the scene's), projecting them back into their
    valid ranges after every step (`project`: never used outside them). Returns (best values,
    their survival, the survival trace of the best start (iters + 1,)).
    """
    names_ = names_ or names(params.layout.name)
    starts = starts or [default_values(params)]
    fixed = {k: v for k, v in default_values(params).items() if k not in names_}

    def survival(v):
        return smooth_return(env, with_values(params, {**fixed, **v}), key, policy, steps, hard_obs=hard_obs)[1]

    grad = jax.jit(jax.value_and_grad(survival))
    opt = optax.adam(lr)
    best = None
    for start in starts:
        v = project({k: jnp.asarray(start[k], jnp.float32) for k in names_})
        state, trace = opt.init(v), []
        for _ in range(iters):
            s, g = grad(v)
            trace.append(float(s))
            updates, state = opt.update(g, state)
            v = project(optax.apply_updates(v, updates))
        final = float(jax.jit(survival)(v))
        trace.append(final)
        if best is None or final < best[1]:
            best = ({**fixed, **v}, final, trace)
    return best
