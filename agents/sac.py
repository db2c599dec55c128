"""Soft Actor-Critic (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications").

Twin Q networks (one fused ensemble) with Polyak-averaged targets, a tanh-Gaussian policy, automatic
entropy tuning towards `target_entropy` (default -|A|), an on-device ring replay buffer and optional
observation normalisation. One training chunk is a `lax.scan` over iterations; an iteration steps
every environment once and then takes `grad_updates_per_step` gradient steps.
"""

import dataclasses
import functools
from typing import Any, NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from brax.envs.base import Env, State

from agents import networks, normalizer, replay, rollout
from agents.learner import Learner


@dataclasses.dataclass(frozen=True)
class SACConfig:
    """Hyperparameters; hydra's `algo.*` keys override them."""

    total_steps: int = 200_000  # environment steps, summed over the parallel environments
    num_envs: int = 16
    learning_starts: int = 2_000  # environment steps of uniform random actions before learning
    grad_updates_per_step: int = 4  # gradient steps per step of all environments
    batch_size: int = 256
    buffer_size: int = 100_000  # transitions (rounded down to a multiple of num_envs)
    learning_rate: float = 3e-4
    discount: float = 0.99
    tau: float = 0.005  # Polyak rate of the target critics
    # A small start: under a sparse reward the entropy bonus alpha * H per step dwarfs the step
    # penalty, and reaching the goal (which ends the episode and its bonus) looks bad; with alpha
    # starting at 1 the Panda reach policy learned to avoid the target (success below random).
    init_alpha: float = 0.05
    target_entropy: float | None = None  # default -action_size
    reward_scale: float = 1.0
    normalize_observations: bool = True
    num_chunks: int = 20  # training is cut into this many jitted chunks (progress, logs, checkpoints)

    def __post_init__(self):
        for name in ("total_steps", "num_envs", "grad_updates_per_step", "batch_size", "buffer_size", "num_chunks"):
            if getattr(self, name) <= 0:
                raise ValueError(f"algo.{name} must be > 0, got {getattr(self, name)!r}")
        if self.learning_starts < 0:
            raise ValueError(f"algo.learning_starts must be >= 0, got {self.learning_starts!r}")
        if not 0.0 <= self.discount <= 1.0:
            raise ValueError(f"algo.discount must be in [0, 1], got {self.discount!r}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"algo.tau must be in (0, 1], got {self.tau!r}")
        if self.learning_rate <= 0 or self.init_alpha <= 0:
            raise ValueError("algo.learning_rate and algo.init_alpha must be > 0")
        if self.buffer_size < self.num_envs:
            raise ValueError(f"algo.buffer_size must be >= algo.num_envs ({self.num_envs}), got {self.buffer_size}")


# ---------------------------------------------------------------------------------------------
# Loss pieces, written for a batch and free of any training state.


def soft_q_target(
    r_t: jax.Array,
    terminal_t: jax.Array,
    discount: float,
    q_tp1_min: jax.Array,
    log_pi_tp1: jax.Array,
    alpha: jax.Array,
) -> jax.Array:
    """y_t = r_t + discount (1 - terminal_t) (min_j Q'_j(s_tp1, a_tp1) - alpha log pi(a_tp1 | s_tp1))."""
    return r_t + discount * (1.0 - terminal_t) * (q_tp1_min - alpha * log_pi_tp1)


def critic_loss_value(q_t: jax.Array, y_t: jax.Array) -> jax.Array:
    """0.5 sum_j mean_b (Q_j(s_t, a_t) - y_t)^2 for `q_t: [B, num_q]`, `y_t: [B]`."""
    return 0.5 * jnp.sum(jnp.mean((q_t - y_t[:, None]) ** 2, axis=0))


def actor_loss_value(q_t: jax.Array, log_pi_t: jax.Array, alpha: jax.Array) -> jax.Array:
    """mean_b (alpha log pi(a_t | s_t) - min_j Q_j(s_t, a_t)), a_t drawn from the current policy."""
    return jnp.mean(alpha * log_pi_t - jnp.min(q_t, axis=-1))


def alpha_loss_value(log_alpha: jax.Array, log_pi_t: jax.Array, target_entropy: float) -> jax.Array:
    """mean_b -log_alpha (log pi(a_t | s_t) + target_entropy), gradient to log_alpha only."""
    return -jnp.mean(log_alpha * jax.lax.stop_gradient(log_pi_t + target_entropy))


# ---------------------------------------------------------------------------------------------
# Training state.


class Learning(NamedTuple):
    """Everything the gradient steps change."""

    actor: Any
    critic: Any
    target_critic: Any
    log_alpha: jax.Array
    actor_opt: Any
    critic_opt: Any
    alpha_opt: Any


class TrainState(NamedTuple):
    learning: Learning
    obs_stats: normalizer.RunningStats
    buffer: replay.ReplayBuffer
    env_state: State
    key: jax.Array
    env_steps: jax.Array  # [] int
    updates: jax.Array  # [] int


class _Setup(NamedTuple):
    """What the pure functions below need besides the state (static under jit)."""

    cfg: SACConfig
    env: Env
    actor: nn.Module
    critic: nn.Module
    optimizer: optax.GradientTransformation
    target_entropy: float


def _sample_policy(setup: _Setup, actor_params, obs, key):
    mean, log_std = networks.split_policy_output(setup.actor.apply(actor_params, obs))
    return networks.tanh_gaussian_sample(mean, log_std, key)


def _critic_loss(critic_params, setup: _Setup, learning: Learning, batch: rollout.Transition, key):
    cfg = setup.cfg
    alpha = jnp.exp(learning.log_alpha)
    a_tp1, log_pi_tp1 = _sample_policy(setup, learning.actor, batch.next_obs, key)
    q_tp1 = setup.critic.apply(learning.target_critic, batch.next_obs, a_tp1)
    y_t = soft_q_target(cfg.reward_scale * batch.reward, batch.terminal, cfg.discount, q_tp1.min(-1), log_pi_tp1, alpha)
    q_t = setup.critic.apply(critic_params, batch.obs, batch.action)
    return critic_loss_value(q_t, jax.lax.stop_gradient(y_t)), q_t.mean()


def _actor_loss(actor_params, setup: _Setup, learning: Learning, obs, key):
    a_t, log_pi_t = _sample_policy(setup, actor_params, obs, key)
    q_t = setup.critic.apply(learning.critic, obs, a_t)
    return actor_loss_value(q_t, log_pi_t, jnp.exp(learning.log_alpha)), log_pi_t


def _gradient_step(setup: _Setup, learning: Learning, batch: rollout.Transition, key):
    """Critic, then actor and temperature, then the targets: one SAC update on `batch`."""
    key_critic, key_actor = jax.random.split(key)
    (critic_loss, q_mean), grads = jax.value_and_grad(_critic_loss, has_aux=True)(
        learning.critic, setup, learning, batch, key_critic
    )
    updates, critic_opt = setup.optimizer.update(grads, learning.critic_opt)
    learning = learning._replace(critic=optax.apply_updates(learning.critic, updates), critic_opt=critic_opt)

    (actor_loss, log_pi), grads = jax.value_and_grad(_actor_loss, has_aux=True)(
        learning.actor, setup, learning, batch.obs, key_actor
    )
    updates, actor_opt = setup.optimizer.update(grads, learning.actor_opt)
    actor = optax.apply_updates(learning.actor, updates)

    alpha_loss, grad = jax.value_and_grad(alpha_loss_value)(learning.log_alpha, log_pi, setup.target_entropy)
    updates, alpha_opt = setup.optimizer.update(grad, learning.alpha_opt)
    log_alpha = optax.apply_updates(learning.log_alpha, updates)

    target = optax.incremental_update(learning.critic, learning.target_critic, setup.cfg.tau)
    learning = learning._replace(
        actor=actor, actor_opt=actor_opt, log_alpha=log_alpha, alpha_opt=alpha_opt, target_critic=target
    )
    metrics = {
        "critic_loss": critic_loss,
        "actor_loss": actor_loss,
        "alpha_loss": alpha_loss,
        "alpha": jnp.exp(log_alpha),
        "q": q_mean,
        "entropy": -log_pi.mean(),
    }
    return learning, metrics


def _normalized(stats, batch: rollout.Transition, enabled: bool) -> rollout.Transition:
    if not enabled:
        return batch
    return batch._replace(
        obs=normalizer.normalize(stats, batch.obs), next_obs=normalizer.normalize(stats, batch.next_obs)
    )


def _act(setup: _Setup, ts: TrainState, key, random: bool):
    """Actions for every environment: uniform in [-1, 1] while warming up, else sampled from pi."""
    num_envs, action_size = setup.cfg.num_envs, setup.env.action_size
    if random:
        return jax.random.uniform(key, (num_envs, action_size), minval=-1.0, maxval=1.0)
    obs = normalizer.normalize(ts.obs_stats, ts.env_state.obs) if setup.cfg.normalize_observations else ts.env_state.obs
    return _sample_policy(setup, ts.learning.actor, obs, key)[0]


def _env_iteration(setup: _Setup, ts: TrainState, random: bool) -> tuple[TrainState, dict]:
    key, key_act, key_reset = jax.random.split(ts.key, 3)
    action = _act(setup, ts, key_act, random)
    env_state, transition = rollout.step(setup.env, ts.env_state, action, key_reset)
    obs_stats = normalizer.update(ts.obs_stats, transition.obs) if setup.cfg.normalize_observations else ts.obs_stats
    ts = ts._replace(
        buffer=replay.add(ts.buffer, transition),
        env_state=env_state,
        obs_stats=obs_stats,
        key=key,
        env_steps=ts.env_steps + setup.cfg.num_envs,
    )
    return ts, rollout.episode_sums(env_state)


def _train_iteration(setup: _Setup, ts: TrainState, _) -> tuple[TrainState, dict]:
    ts, episodes = _env_iteration(setup, ts, random=False)
    key, key_updates = jax.random.split(ts.key)

    def update(learning, key):
        key_sample, key_step = jax.random.split(key)
        batch = replay.sample(ts.buffer, key_sample, setup.cfg.batch_size)
        batch = _normalized(ts.obs_stats, batch, setup.cfg.normalize_observations)
        return _gradient_step(setup, learning, batch, key_step)

    keys = jax.random.split(key_updates, setup.cfg.grad_updates_per_step)
    learning, losses = jax.lax.scan(update, ts.learning, keys)
    ts = ts._replace(learning=learning, key=key, updates=ts.updates + setup.cfg.grad_updates_per_step)
    return ts, {**episodes, **jax.tree.map(jnp.mean, losses)}


def _warmup_iteration(setup: _Setup, ts: TrainState, _) -> tuple[TrainState, None]:
    return _env_iteration(setup, ts, random=True)[0], None


def _summarise(metrics: dict) -> dict:
    """Chunk metrics: episode means over the episodes that ended, loss means over iterations."""
    episodes = jnp.sum(metrics.pop("episodes"))
    out = {"episodes": episodes}
    for k in rollout.EPISODE_KEYS:
        if k in metrics:
            out[k] = jnp.sum(metrics.pop(k)) / jnp.maximum(episodes, 1.0)
    out.update(jax.tree.map(jnp.mean, metrics))
    return out


def _init(setup: _Setup, warmup_iterations: int, key: jax.Array) -> TrainState:
    cfg, env = setup.cfg, setup.env
    key, key_env, key_actor, key_critic = jax.random.split(key, 4)
    obs0 = jnp.zeros((1, env.observation_size))
    act0 = jnp.zeros((1, env.action_size))
    actor = setup.actor.init(key_actor, obs0)
    critic = setup.critic.init(key_critic, obs0, act0)
    log_alpha = jnp.log(jnp.asarray(cfg.init_alpha, jnp.float32))
    learning = Learning(
        actor=actor,
        critic=critic,
        target_critic=critic,
        log_alpha=log_alpha,
        actor_opt=setup.optimizer.init(actor),
        critic_opt=setup.optimizer.init(critic),
        alpha_opt=setup.optimizer.init(log_alpha),
    )
    example = rollout.Transition(
        obs=obs0[0], action=act0[0], reward=jnp.zeros(()), next_obs=obs0[0], terminal=jnp.zeros(()), done=jnp.zeros(())
    )
    capacity = (cfg.buffer_size // cfg.num_envs) * cfg.num_envs
    ts = TrainState(
        learning=learning,
        obs_stats=normalizer.init(env.observation_size),
        buffer=replay.init(example, capacity),
        env_state=rollout.reset(env, key_env, cfg.num_envs),
        key=key,
        env_steps=jnp.zeros((), jnp.int32),
        updates=jnp.zeros((), jnp.int32),
    )
    ts, _ = jax.lax.scan(functools.partial(_warmup_iteration, setup), ts, None, length=warmup_iterations)
    return ts


def _train_chunk(setup: _Setup, iterations: int, ts: TrainState) -> tuple[TrainState, dict]:
    ts, metrics = jax.lax.scan(functools.partial(_train_iteration, setup), ts, None, length=iterations)
    return ts, _summarise(metrics)


def _policy(setup: _Setup, ts: TrainState, obs: jax.Array) -> jax.Array:
    if setup.cfg.normalize_observations:
        obs = normalizer.normalize(ts.obs_stats, obs)
    mean, _ = networks.split_policy_output(setup.actor.apply(ts.learning.actor, obs))
    return jnp.tanh(mean)


def make(cfg: SACConfig, env: Env, network: str = "default") -> Learner:
    """A SAC learner for `env`; the run is `cfg.num_chunks` chunks after the warm-up."""
    hidden, activation = networks.NETWORKS[network]
    setup = _Setup(
        cfg=cfg,
        env=env,
        actor=networks.MLP(hidden, 2 * env.action_size, activation),
        critic=networks.QEnsemble(hidden, 2, activation),
        optimizer=optax.adam(cfg.learning_rate),
        target_entropy=-float(env.action_size) if cfg.target_entropy is None else cfg.target_entropy,
    )
    warmup_iterations = -(-min(cfg.learning_starts, cfg.total_steps) // cfg.num_envs)
    train_iterations = cfg.total_steps // cfg.num_envs - warmup_iterations
    if train_iterations < cfg.num_chunks:
        raise ValueError(
            f"algo.total_steps={cfg.total_steps} leaves {max(train_iterations, 0)} training iterations of "
            f"{cfg.num_envs} environment steps after {warmup_iterations * cfg.num_envs} warm-up steps; "
            f"need at least algo.num_chunks={cfg.num_chunks}"
        )
    iterations = train_iterations // cfg.num_chunks
    return Learner(
        init=functools.partial(_init, setup, warmup_iterations),
        train=functools.partial(_train_chunk, setup, iterations),
        policy=functools.partial(_policy, setup),
        warmup_steps=warmup_iterations * cfg.num_envs,
        chunk_steps=iterations * cfg.num_envs,
        num_chunks=cfg.num_chunks,
    )
