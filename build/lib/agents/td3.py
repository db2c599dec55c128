"""TD3 (Fujimoto et al. 2018, "Addressing Function Approximation Error in Actor-Critic Methods") and
DDPG (Lillicrap et al. 2016) as its special case.

TD3: twin critics (one fused ensemble), target policy smoothing with clipped Gaussian noise, the
actor and the targets updated every `policy_delay` critic steps, Gaussian exploration noise. DDPG is
the same update with one critic, no smoothing and no delay: `algo=ddpg` is a `TD3Config` with those
defaults, not a second implementation. Both run in the shared off-policy loop (`agents/off_policy.py`).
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
class TD3Config:
    """Hyperparameters; the command line's `algo.*` keys override them."""

    total_steps: int = 200_000  # environment steps, summed over the parallel environments
    num_envs: int = 16
    learning_starts: int = 2_000  # environment steps of uniform random actions before learning
    grad_updates_per_step: int = 4  # critic steps per step of all environments
    batch_size: int = 256
    buffer_size: int = 100_000
    learning_rate: float = 3e-4
    discount: float = 0.99
    tau: float = 0.005  # Polyak rate of the target networks
    num_critics: int = 2  # the target takes the minimum over the critics
    policy_delay: int = 2  # critic steps per actor and target step
    policy_noise: float = 0.2  # std of the target policy smoothing noise
    noise_clip: float = 0.5
    # std of the Gaussian noise on the actions while collecting; larger than the paper's 0.1, which
    # explores too little to find the sparse reach reward (0.08 success after 30k steps against 0.8)
    exploration_noise: float = 0.3
    reward_scale: float = 1.0
    normalize_observations: bool = True
    num_chunks: int = 20

    def __post_init__(self):
        off_policy.check_config(self)
        if self.num_critics < 1 or self.policy_delay < 1:
            raise ValueError("algo.num_critics and algo.policy_delay must be >= 1")
        if min(self.policy_noise, self.noise_clip, self.exploration_noise) < 0 or self.learning_rate <= 0:
            raise ValueError("algo.policy_noise, noise_clip and exploration_noise must be >= 0, learning_rate > 0")


@dataclasses.dataclass(frozen=True)
class DDPGConfig(TD3Config):
    """DDPG: one critic, no target smoothing, actor and targets updated at every critic step."""

    num_critics: int = 1
    policy_delay: int = 1
    policy_noise: float = 0.0
    noise_clip: float = 0.0


# ---------------------------------------------------------------------------------------------
# Loss pieces, written for a batch and free of any training state.


def smoothed_target_action(mu_tp1: jax.Array, noise: jax.Array, noise_clip: float) -> jax.Array:
    """a_tp1 = clip(mu'(s_tp1) + clip(noise, -c, c), -1, 1) (target policy smoothing)."""
    return jnp.clip(mu_tp1 + jnp.clip(noise, -noise_clip, noise_clip), -1.0, 1.0)


def td3_target(r_t: jax.Array, terminal_t: jax.Array, discount: float, q_tp1: jax.Array) -> jax.Array:
    """y_t = r_t + discount (1 - terminal_t) min_j Q'_j(s_tp1, a_tp1), `q_tp1: [B, num_critics]`."""
    return r_t + discount * (1.0 - terminal_t) * jnp.min(q_tp1, axis=-1)


def actor_loss_value(q1_t: jax.Array) -> jax.Array:
    """-mean_b Q_1(s_t, mu(s_t)): the deterministic policy gradient through the first critic."""
    return -jnp.mean(q1_t)


# ---------------------------------------------------------------------------------------------


class Learning(NamedTuple):
    actor: Any
    critic: Any
    target_actor: Any
    target_critic: Any
    actor_opt: Any
    critic_opt: Any
    steps: jax.Array  # [] int, critic steps taken (for the policy delay)


class _Setup(NamedTuple):
    cfg: TD3Config
    actor: nn.Module
    critic: nn.Module
    optimizer: optax.GradientTransformation
    observation_size: int
    action_size: int


def _mu(setup: _Setup, params, obs):
    return jnp.tanh(setup.actor.apply(params, obs))


def _critic_loss(critic_params, setup: _Setup, learning: Learning, batch: rollout.Transition, key):
    cfg = setup.cfg
    mu_tp1 = _mu(setup, learning.target_actor, batch.next_obs)
    noise = cfg.policy_noise * jax.random.normal(key, mu_tp1.shape)
    a_tp1 = smoothed_target_action(mu_tp1, noise, cfg.noise_clip)
    q_tp1 = setup.critic.apply(learning.target_critic, batch.next_obs, a_tp1)
    y_t = td3_target(cfg.reward_scale * batch.reward, batch.terminal, cfg.discount, q_tp1)
    q_t = setup.critic.apply(critic_params, batch.obs, batch.action)
    return off_policy.critic_loss(q_t, jax.lax.stop_gradient(y_t)), q_t.mean()


def _actor_loss(actor_params, setup: _Setup, learning: Learning, obs):
    q_t = setup.critic.apply(learning.critic, obs, _mu(setup, actor_params, obs))
    return actor_loss_value(q_t[..., 0])


def _select(flag: jax.Array, new: Any, old: Any) -> Any:
    return jax.tree.map(lambda n, o: jnp.where(flag, n, o), new, old)


def _gradient_step(setup: _Setup, learning: Learning, batch: rollout.Transition, key):
    """A critic step; every `policy_delay`-th step also an actor step and a target update."""
    cfg = setup.cfg
    (critic_loss, q_mean), grads = jax.value_and_grad(_critic_loss, has_aux=True)(
        learning.critic, setup, learning, batch, key
    )
    updates, critic_opt = setup.optimizer.update(grads, learning.critic_opt)
    critic = optax.apply_updates(learning.critic, updates)
    learning = learning._replace(critic=critic, critic_opt=critic_opt, steps=learning.steps + 1)

    actor_loss, grads = jax.value_and_grad(_actor_loss)(learning.actor, setup, learning, batch.obs)
    updates, actor_opt = setup.optimizer.update(grads, learning.actor_opt)
    actor = optax.apply_updates(learning.actor, updates)
    delayed = learning.steps % cfg.policy_delay == 0
    actor, actor_opt = _select(delayed, (actor, actor_opt), (learning.actor, learning.actor_opt))
    target_actor = _select(
        delayed, optax.incremental_update(actor, learning.target_actor, cfg.tau), learning.target_actor
    )
    target_critic = _select(
        delayed, optax.incremental_update(critic, learning.target_critic, cfg.tau), learning.target_critic
    )
    learning = learning._replace(
        actor=actor, actor_opt=actor_opt, target_actor=target_actor, target_critic=target_critic
    )
    return learning, {"critic_loss": critic_loss, "actor_loss": actor_loss, "q": q_mean}


def _init_learning(setup: _Setup, key: jax.Array) -> Learning:
    key_actor, key_critic = jax.random.split(key)
    obs0, act0 = jnp.zeros((1, setup.observation_size)), jnp.zeros((1, setup.action_size))
    actor = setup.actor.init(key_actor, obs0)
    critic = setup.critic.init(key_critic, obs0, act0)
    return Learning(
        actor=actor,
        critic=critic,
        target_actor=actor,
        target_critic=critic,
        actor_opt=setup.optimizer.init(actor),
        critic_opt=setup.optimizer.init(critic),
        steps=jnp.zeros((), jnp.int32),
    )


def _explore(setup: _Setup, learning: Learning, obs: jax.Array, key: jax.Array) -> jax.Array:
    mu = _mu(setup, learning.actor, obs)
    return jnp.clip(mu + setup.cfg.exploration_noise * jax.random.normal(key, mu.shape), -1.0, 1.0)


def _act(setup: _Setup, learning: Learning, obs: jax.Array) -> jax.Array:
    return _mu(setup, learning.actor, obs)


def make(cfg: TD3Config, env: Env, network: str = "default") -> Learner:
    """A TD3 (or, with a `DDPGConfig`, DDPG) learner for `env`."""
    hidden, activation = networks.NETWORKS[network]
    setup = _Setup(
        cfg=cfg,
        actor=networks.MLP(hidden, env.action_size, activation),
        critic=networks.QEnsemble(hidden, cfg.num_critics, activation),
        optimizer=optax.adam(cfg.learning_rate),
        observation_size=env.observation_size,
        action_size=env.action_size,
    )
    return off_policy.make(cfg, env, off_policy.bind(setup, _init_learning, _explore, _gradient_step, _act))
