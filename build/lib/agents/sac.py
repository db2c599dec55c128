"""Soft Actor-Critic (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications").

Twin Q networks (one fused ensemble) with Polyak-averaged targets, a tanh-Gaussian policy, automatic
entropy tuning towards `target_entropy` (default -|A|), an on-device ring replay buffer and optional
observation normalisation, in the loop shared with TD3 and DDPG (`agents/off_policy.py`).
"""

import dataclasses
from typing import Any, NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from brax.envs.base import Env

from agents import networks, off_policy, rollout
from agents.learner import Learner


@dataclasses.dataclass(frozen=True)
class SACConfig:
    """Hyperparameters; the command line's `algo.*` keys override them."""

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
        off_policy.check_config(self)
        if self.learning_rate <= 0 or self.init_alpha <= 0:
            raise ValueError("algo.learning_rate and algo.init_alpha must be > 0")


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


class _Setup(NamedTuple):
    """What the pure functions below need besides the learning state (static under jit)."""

    cfg: SACConfig
    actor: nn.Module
    critic: nn.Module
    optimizer: optax.GradientTransformation
    target_entropy: float
    observation_size: int
    action_size: int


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
    return 0.5 * off_policy.critic_loss(q_t, jax.lax.stop_gradient(y_t)), q_t.mean()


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


def _init_learning(setup: _Setup, key: jax.Array) -> Learning:
    key_actor, key_critic = jax.random.split(key)
    obs0, act0 = jnp.zeros((1, setup.observation_size)), jnp.zeros((1, setup.action_size))
    actor = setup.actor.init(key_actor, obs0)
    critic = setup.critic.init(key_critic, obs0, act0)
    log_alpha = jnp.log(jnp.asarray(setup.cfg.init_alpha, jnp.float32))
    return Learning(
        actor=actor,
        critic=critic,
        target_critic=critic,
        log_alpha=log_alpha,
        actor_opt=setup.optimizer.init(actor),
        critic_opt=setup.optimizer.init(critic),
        alpha_opt=setup.optimizer.init(log_alpha),
    )


def _explore(setup: _Setup, learning: Learning, obs: jax.Array, key: jax.Array) -> jax.Array:
    return _sample_policy(setup, learning.actor, obs, key)[0]


def _act(setup: _Setup, learning: Learning, obs: jax.Array) -> jax.Array:
    mean, _ = networks.split_policy_output(setup.actor.apply(learning.actor, obs))
    return jnp.tanh(mean)


def make(cfg: SACConfig, env: Env, network: str = "default") -> Learner:
    """A SAC learner for `env` in the shared off-policy loop (`agents/off_policy.py`)."""
    hidden, activation = networks.NETWORKS[network]
    setup = _Setup(
        cfg=cfg,
        actor=networks.MLP(hidden, 2 * env.action_size, activation),
        critic=networks.QEnsemble(hidden, 2, activation),
        optimizer=optax.adam(cfg.learning_rate),
        target_entropy=-float(env.action_size) if cfg.target_entropy is None else cfg.target_entropy,
        observation_size=env.observation_size,
        action_size=env.action_size,
    )
    return off_policy.make(cfg, env, off_policy.bind(setup, _init_learning, _explore, _gradient_step, _act))
