"""The loop shared by the replay-based agents (SAC, TD3, DDPG).

An iteration steps every environment once with the method's exploration policy, writes the batch of
transitions into the on-device ring buffer, updates the observation statistics, then takes
`grad_updates_per_step` gradient steps on uniformly sampled batches. A chunk is a `lax.scan` over
iterations, jitted as a whole. The first iterations, until `learning_starts` steps are taken, are the
warm-up: uniform random actions fill the buffer and no gradient step is taken. They run in the same
program as the rest (the environment's step, MJX's physics, is traced and compiled once, not again
for a separate warm-up program). The methods supply only their networks and updates (`Method`).
"""

import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State

from agents import normalizer, replay, rollout
from agents.learner import Learner


class Method(NamedTuple):
    """What an off-policy method supplies; `learning` is its own pytree of networks and optimisers."""

    init: Callable[[jax.Array], Any]  # key -> learning
    explore: Callable[[Any, jax.Array, jax.Array], jax.Array]  # (learning, obs [B, O], key) -> action [B, A]
    update: Callable[[Any, rollout.Transition, jax.Array], tuple[Any, dict]]  # one gradient step
    act: Callable[[Any, jax.Array], jax.Array]  # deterministic action (learning, obs [B, O]) -> [B, A]


def bind(setup: Any, init, explore, update, act) -> Method:
    """A method's functions of (setup, ...) with its setup (networks, optimisers, config) bound."""
    return Method(*(functools.partial(f, setup) for f in (init, explore, update, act)))


def check_config(cfg: Any) -> None:
    """The checks every off-policy config needs (the loop's own keys); ValueError names the key."""
    for name in ("total_steps", "num_envs", "grad_updates_per_step", "batch_size", "buffer_size", "num_chunks"):
        if getattr(cfg, name) <= 0:
            raise ValueError(f"algo.{name} must be > 0, got {getattr(cfg, name)!r}")
    if cfg.learning_starts < 0:
        raise ValueError(f"algo.learning_starts must be >= 0, got {cfg.learning_starts!r}")
    if not 0.0 <= cfg.discount <= 1.0:
        raise ValueError(f"algo.discount must be in [0, 1], got {cfg.discount!r}")
    if not 0.0 < cfg.tau <= 1.0:
        raise ValueError(f"algo.tau must be in (0, 1], got {cfg.tau!r}")
    if cfg.buffer_size < cfg.num_envs:
        raise ValueError(f"algo.buffer_size must be >= algo.num_envs ({cfg.num_envs}), got {cfg.buffer_size}")


def critic_loss(q_t: jax.Array, y_t: jax.Array) -> jax.Array:
    """sum_j mean_b (Q_j(s_t, a_t) - y_t)^2 for `q_t: [B, critics]`, `y_t: [B]`: the regression of every
    critic of an ensemble on one target (SAC halves it, as its paper writes the loss; TD3 does not)."""
    return jnp.sum(jnp.mean((q_t - y_t[:, None]) ** 2, axis=0))


class TrainState(NamedTuple):
    learning: Any
    obs_stats: normalizer.RunningStats
    buffer: replay.ReplayBuffer
    env_state: State
    key: jax.Array
    env_steps: jax.Array  # [] int
    updates: jax.Array  # [] int


class _Setup(NamedTuple):
    cfg: Any  # the method's config: total_steps, num_envs, learning_starts, grad_updates_per_step, ...
    env: Env
    method: Method
    warmup_steps: int  # env steps of uniform random actions, no learning (learning_starts, whole iterations)


def _observe(setup: _Setup, stats: normalizer.RunningStats, obs: jax.Array) -> jax.Array:
    return normalizer.observe(stats, obs, setup.cfg.normalize_observations)


def _env_iteration(setup: _Setup, ts: TrainState, warm: jax.Array) -> tuple[TrainState, dict]:
    cfg = setup.cfg
    key, key_act, key_random, key_reset = jax.random.split(ts.key, 4)
    random = jax.random.uniform(key_random, (cfg.num_envs, setup.env.action_size), minval=-1.0, maxval=1.0)
    explore = setup.method.explore(ts.learning, _observe(setup, ts.obs_stats, ts.env_state.obs), key_act)
    action = jnp.where(warm, random, explore)
    env_state, transition = rollout.step(setup.env, ts.env_state, action, key_reset)
    obs_stats = normalizer.update(ts.obs_stats, transition.obs) if cfg.normalize_observations else ts.obs_stats
    ts = ts._replace(
        buffer=replay.add(ts.buffer, transition),
        env_state=env_state,
        obs_stats=obs_stats,
        key=key,
        env_steps=ts.env_steps + cfg.num_envs,
    )
    return ts, rollout.episode_sums(setup.env, env_state)


def _gradient_step(setup: _Setup, ts: TrainState, learning: Any, key: jax.Array) -> tuple[Any, dict]:
    key_sample, key_update = jax.random.split(key)
    batch = replay.sample(ts.buffer, key_sample, setup.cfg.batch_size)
    batch = batch._replace(
        obs=_observe(setup, ts.obs_stats, batch.obs), next_obs=_observe(setup, ts.obs_stats, batch.next_obs)
    )
    return setup.method.update(learning, batch, key_update)


def _train_iteration(setup: _Setup, ts: TrainState, _) -> tuple[TrainState, dict]:
    warm = ts.env_steps < setup.warmup_steps
    ts, episodes = _env_iteration(setup, ts, warm)
    key, key_updates = jax.random.split(ts.key)
    keys = jax.random.split(key_updates, setup.cfg.grad_updates_per_step)

    def learn(learning):
        learning, losses = jax.lax.scan(functools.partial(_gradient_step, setup, ts), learning, keys)
        return learning, jax.tree.map(jnp.mean, losses)

    def wait(learning):  # the warm-up: no gradient step (its losses read as 0)
        shapes = jax.eval_shape(learn, learning)[1]
        return learning, jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), shapes)

    learning, losses = jax.lax.cond(warm, wait, learn, ts.learning)
    updates = ts.updates + jnp.where(warm, 0, setup.cfg.grad_updates_per_step)
    ts = ts._replace(learning=learning, key=key, updates=updates)
    return ts, {**episodes, **losses}


def _init(setup: _Setup, key: jax.Array) -> TrainState:
    cfg, env = setup.cfg, setup.env
    key, key_env, key_learning = jax.random.split(key, 3)
    obs0, act0 = jnp.zeros(env.observation_size), jnp.zeros(env.action_size)
    example = rollout.Transition(obs=obs0, action=act0, reward=0.0, next_obs=obs0, terminal=0.0, done=0.0)
    ts = TrainState(
        learning=setup.method.init(key_learning),
        obs_stats=normalizer.init(env.observation_size),
        buffer=replay.init(example, _capacity(cfg)),
        env_state=rollout.reset(env, key_env, cfg.num_envs),
        key=key,
        env_steps=jnp.zeros((), jnp.int32),
        updates=jnp.zeros((), jnp.int32),
    )
    return ts


def _capacity(cfg) -> int:
    return (cfg.buffer_size // cfg.num_envs) * cfg.num_envs


def _train_chunk(setup: _Setup, ts: TrainState, iterations: int) -> tuple[TrainState, dict]:
    ts, metrics = jax.lax.scan(functools.partial(_train_iteration, setup), ts, None, length=iterations)
    return ts, rollout.summarise(metrics)


def _policy(setup: _Setup, ts: TrainState, obs: jax.Array) -> jax.Array:
    return setup.method.act(ts.learning, _observe(setup, ts.obs_stats, obs))


def make(cfg: Any, env: Env, method: Method) -> Learner:
    """A learner running `method` in the shared loop."""
    warmup_iterations = -(-min(cfg.learning_starts, cfg.total_steps) // cfg.num_envs)
    train_iterations = cfg.total_steps // cfg.num_envs - warmup_iterations
    if train_iterations < 1:
        # the warm-up takes learning_starts steps rounded up to whole steps of all envs, then one
        # training iteration takes num_envs more
        needed = (-(-cfg.learning_starts // cfg.num_envs) + 1) * cfg.num_envs
        raise ValueError(
            f"algo.total_steps={cfg.total_steps} leaves no training iteration of {cfg.num_envs} environment steps "
            f"after the warm-up (algo.learning_starts={cfg.learning_starts}); need algo.total_steps >= {needed} "
            "(algo.learning_starts + algo.num_envs, rounded up to a multiple of algo.num_envs)"
        )
    iterations = warmup_iterations + train_iterations
    chunks = min(cfg.num_chunks, iterations)
    setup = _Setup(cfg, env, method, warmup_iterations * cfg.num_envs)
    return Learner(
        init=functools.partial(_init, setup),
        train=functools.partial(_train_chunk, setup),
        policy=functools.partial(_policy, setup),
        steps_per_iteration=cfg.num_envs,
        iterations=iterations // chunks * chunks,  # whole chunks: one program
        num_chunks=chunks,
        num_envs=cfg.num_envs,
        batch_fields=("buffer", "env_state"),  # the buffer's rows; its index and size are scalars
    )
