"""Proximal Policy Optimization (Schulman et al. 2017) with GAE (Schulman et al. 2016).

An iteration rolls every environment `unroll_length` steps with the current Gaussian policy, computes
GAE(lambda) advantages, then takes `update_epochs` passes over the batch in `num_minibatches`
shuffled minibatches: clipped surrogate, value loss (optionally clipped), entropy bonus, gradient
norm clipping. Truncation is handled apart from termination: a truncated step bootstraps from the
value of its true next observation, a terminated one does not, and neither carries the advantage
across the episode boundary. A chunk is a `lax.scan` over iterations, jitted as a whole.
"""

import dataclasses
import functools
from typing import Any, NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from brax.envs.base import Env, State

from agents import networks, normalizer, rollout
from agents.learner import Learner


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """Hyperparameters; the command line's `algo.*` keys override them."""

    total_steps: int = 3_000_000  # environment steps, summed over the parallel environments
    num_envs: int = 128
    unroll_length: int = 32  # steps per environment per iteration
    update_epochs: int = 4
    num_minibatches: int = 4
    learning_rate: float = 3e-4
    # > 0: the learning rate adapts to keep each minibatch's KL to the rollout's policy near this
    # (divided by 1.5 above twice it, multiplied by 1.5 below half of it, within [1e-5, 1e-2]; as
    # rsl_rl's rule, the KL is that of the parameters before the step, 0 at an iteration's first);
    # as the policy's noise shrinks toward millimetre precision, fixed steps grow too large
    desired_kl: float = 0.0
    discount: float = 0.99
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    clip_value: bool = True  # clip the value update to clip_epsilon around the rollout's values
    value_coef: float = 0.5
    entropy_coef: float = 0.0
    max_grad_norm: float = 0.5
    normalize_advantages: bool = True
    normalize_observations: bool = True
    reward_scale: float = 1.0
    init_log_std: float = -0.5
    # the policy's noise from the observation (a second MLP) instead of one vector for every state;
    # see networks.GaussianPolicy
    state_dependent_std: bool = False
    # > 0: a penalty on the policy's mean beyond [-bound, bound] (`bound_loss`, rl_games' bounds loss).
    # The env clips actions to [-1, 1]; a mean far past that samples only clipped actions, which all
    # act alike, so the surrogate gives it no way back and its state's action is stuck at the bound
    bound_coef: float = 0.0
    bound: float = 1.1
    num_chunks: int = 20

    def __post_init__(self):
        for name in ("total_steps", "num_envs", "unroll_length", "update_epochs", "num_minibatches", "num_chunks"):
            if getattr(self, name) <= 0:
                raise ValueError(f"algo.{name} must be > 0, got {getattr(self, name)!r}")
        if (self.num_envs * self.unroll_length) % self.num_minibatches:
            raise ValueError(
                f"algo.num_minibatches={self.num_minibatches} must divide algo.num_envs * algo.unroll_length "
                f"= {self.num_envs * self.unroll_length}"
            )
        for name in ("discount", "gae_lambda"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"algo.{name} must be in [0, 1], got {getattr(self, name)!r}")
        if self.clip_epsilon <= 0 or self.learning_rate <= 0 or self.max_grad_norm <= 0:
            raise ValueError("algo.clip_epsilon, algo.learning_rate and algo.max_grad_norm must be > 0")
        if self.desired_kl < 0:
            raise ValueError(f"algo.desired_kl must be >= 0 (0: a fixed learning rate), got {self.desired_kl!r}")
        if self.bound_coef < 0 or self.bound <= 0:
            raise ValueError(f"algo.bound_coef must be >= 0 and algo.bound > 0, got {(self.bound_coef, self.bound)!r}")


# ---------------------------------------------------------------------------------------------
# Loss pieces, free of any training state.


def gae(
    r_t: jax.Array,
    v_t: jax.Array,
    v_tp1: jax.Array,
    terminal_t: jax.Array,
    done_t: jax.Array,
    discount: float,
    lam: float,
) -> tuple[jax.Array, jax.Array]:
    """GAE(lambda) advantages and value targets, `[T, B]` each.

    delta_t = r_t + discount (1 - terminal_t) V(s_tp1) - V(s_t), with s_tp1 the true next state
    (also at a truncation); A_t = delta_t + discount lam (1 - done_t) A_tp1.
    """
    delta = r_t + discount * (1.0 - terminal_t) * v_tp1 - v_t

    def backward(next_adv, x):
        delta_t, done = x
        adv = delta_t + discount * lam * (1.0 - done) * next_adv
        return adv, adv

    _, adv = jax.lax.scan(backward, jnp.zeros_like(v_t[0]), (delta, done_t), reverse=True)
    return adv, adv + v_t


def clipped_surrogate_loss(
    log_pi: jax.Array, log_pi_old: jax.Array, advantage: jax.Array, epsilon: float
) -> tuple[jax.Array, jax.Array]:
    """-mean min(rho A, clip(rho, 1 - eps, 1 + eps) A), rho = pi / pi_old; also the clip fraction."""
    ratio = jnp.exp(log_pi - log_pi_old)
    clipped = jnp.clip(ratio, 1.0 - epsilon, 1.0 + epsilon)
    loss = -jnp.mean(jnp.minimum(ratio * advantage, clipped * advantage))
    return loss, jnp.mean(jnp.abs(ratio - 1.0) > epsilon)


def kl_estimate(log_pi: jax.Array, log_pi_old: jax.Array) -> jax.Array:
    """KL(pi_old || pi) from samples of pi_old: mean((rho - 1) - log rho), rho = pi / pi_old
    (unbiased and never negative, unlike mean(-log rho))."""
    log_ratio = log_pi - log_pi_old
    return jnp.mean(jnp.expm1(log_ratio) - log_ratio)


LR_BOUNDS = (1e-5, 1e-2)


def adapt_learning_rate(lr: jax.Array, kl: jax.Array, desired_kl: float) -> jax.Array:
    """The KL-adaptive rule: lr / 1.5 when kl > 2 desired, lr * 1.5 when kl < desired / 2."""
    lr = jnp.where(kl > 2.0 * desired_kl, lr / 1.5, jnp.where(kl < desired_kl / 2.0, lr * 1.5, lr))
    return jnp.clip(lr, *LR_BOUNDS)


def value_loss(v: jax.Array, v_old: jax.Array, target: jax.Array, epsilon: float | None) -> jax.Array:
    """0.5 mean (V - R)^2, or with clipping 0.5 mean max((V - R)^2, (V_old + clip(V - V_old) - R)^2)."""
    loss = (v - target) ** 2
    if epsilon is not None:
        v_clipped = v_old + jnp.clip(v - v_old, -epsilon, epsilon)
        loss = jnp.maximum(loss, (v_clipped - target) ** 2)
    return 0.5 * jnp.mean(loss)


def bound_loss(mean: jax.Array, bound: float) -> jax.Array:
    """mean over samples of sum_a max(|mean_a| - bound, 0)^2: zero inside the bound."""
    return jnp.mean(jnp.sum(jnp.maximum(jnp.abs(mean) - bound, 0.0) ** 2, axis=-1))


# ---------------------------------------------------------------------------------------------


class Params(NamedTuple):
    policy: Any
    value: Any


class TrainState(NamedTuple):
    params: Params
    opt_state: Any
    obs_stats: normalizer.RunningStats
    env_state: State
    key: jax.Array
    env_steps: jax.Array  # [] int
    updates: jax.Array  # [] int


class Rollout(NamedTuple):
    """`[T, B, ...]` each; observations are normalised with the statistics the policy acted on."""

    transition: rollout.Transition
    log_pi: jax.Array
    value: jax.Array
    raw_obs: jax.Array


class _Setup(NamedTuple):
    cfg: PPOConfig
    env: Env
    policy: nn.Module
    value: nn.Module
    optimizer: optax.GradientTransformation


def _observe(setup: _Setup, stats, obs):
    return normalizer.observe(stats, obs, setup.cfg.normalize_observations)


def _rollout_step(setup: _Setup, params: Params, stats, carry, key):
    env_state = carry
    key_act, key_reset = jax.random.split(key)
    obs = _observe(setup, stats, env_state.obs)
    mean, log_std = setup.policy.apply(params.policy, obs)
    action = mean + jnp.exp(log_std) * jax.random.normal(key_act, mean.shape)
    log_pi = networks.gaussian_log_prob(action, mean, log_std)
    value = setup.value.apply(params.value, obs)[..., 0]
    next_state, transition = rollout.step(setup.env, env_state, action, key_reset)
    transition = transition._replace(obs=obs, next_obs=_observe(setup, stats, transition.next_obs))
    record = Rollout(transition, log_pi, value, env_state.obs)
    return next_state, (record, rollout.episode_sums(setup.env, next_state))


def _loss(params: Params, setup: _Setup, batch: Rollout, advantage, target):
    cfg = setup.cfg
    t = batch.transition
    mean, log_std = setup.policy.apply(params.policy, t.obs)
    log_pi = networks.gaussian_log_prob(t.action, mean, log_std)
    if cfg.normalize_advantages:
        advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
    policy_loss, clip_fraction = clipped_surrogate_loss(log_pi, batch.log_pi, advantage, cfg.clip_epsilon)
    v = setup.value.apply(params.value, t.obs)[..., 0]
    v_loss = value_loss(v, batch.value, target, cfg.clip_epsilon if cfg.clip_value else None)
    entropy = jnp.mean(networks.gaussian_entropy(log_std))
    total = policy_loss + cfg.value_coef * v_loss - cfg.entropy_coef * entropy
    beyond = bound_loss(mean, cfg.bound)
    if cfg.bound_coef > 0:
        total = total + cfg.bound_coef * beyond
    return total, {
        "bound_loss": beyond,
        "policy_loss": policy_loss,
        "value_loss": v_loss,
        "entropy": entropy,
        "clip_fraction": clip_fraction,
        "approx_kl": jnp.mean(batch.log_pi - log_pi),
        "kl": kl_estimate(log_pi, batch.log_pi),
    }


def _minibatch_step(setup: _Setup, carry, minibatch):
    params, opt_state = carry
    batch, advantage, target = minibatch
    grads, metrics = jax.grad(_loss, has_aux=True)(params, setup, batch, advantage, target)
    if setup.cfg.desired_kl > 0:  # the KL of the parameters before this step sets its rate
        lr = adapt_learning_rate(
            optax.tree_utils.tree_get(opt_state, "learning_rate"), metrics["kl"], setup.cfg.desired_kl
        )
        opt_state = optax.tree_utils.tree_set(opt_state, learning_rate=lr)
        metrics = {**metrics, "learning_rate": lr}
    updates, opt_state = setup.optimizer.update(grads, opt_state, params)
    return (optax.apply_updates(params, updates), opt_state), metrics


def _epoch(setup: _Setup, data, carry, key):
    cfg = setup.cfg
    n = cfg.num_envs * cfg.unroll_length
    perm = jax.random.permutation(key, n)
    shuffled = jax.tree.map(lambda x: x.reshape(n, *x.shape[2:])[perm], data)
    minibatches = jax.tree.map(lambda x: x.reshape(cfg.num_minibatches, -1, *x.shape[1:]), shuffled)
    return jax.lax.scan(functools.partial(_minibatch_step, setup), carry, minibatches)


def _iteration(setup: _Setup, ts: TrainState, _) -> tuple[TrainState, dict]:
    cfg = setup.cfg
    key, key_roll, key_epochs = jax.random.split(ts.key, 3)
    step = functools.partial(_rollout_step, setup, ts.params, ts.obs_stats)
    env_state, (data, episodes) = jax.lax.scan(step, ts.env_state, jax.random.split(key_roll, cfg.unroll_length))
    t = data.transition
    v_tp1 = setup.value.apply(ts.params.value, t.next_obs)[..., 0]
    advantage, target = gae(
        cfg.reward_scale * t.reward, data.value, v_tp1, t.terminal, t.done, cfg.discount, cfg.gae_lambda
    )
    (params, opt_state), metrics = jax.lax.scan(
        functools.partial(_epoch, setup, (data, advantage, target)),
        (ts.params, ts.opt_state),
        jax.random.split(key_epochs, cfg.update_epochs),
    )
    obs_stats = normalizer.update(ts.obs_stats, data.raw_obs) if cfg.normalize_observations else ts.obs_stats
    ts = TrainState(
        params=params,
        opt_state=opt_state,
        obs_stats=obs_stats,
        env_state=env_state,
        key=key,
        env_steps=ts.env_steps + cfg.num_envs * cfg.unroll_length,
        updates=ts.updates + cfg.update_epochs * cfg.num_minibatches,
    )
    episodes = jax.tree.map(jnp.sum, episodes)
    return ts, {**episodes, **jax.tree.map(jnp.mean, metrics)}


def _init(setup: _Setup, key: jax.Array) -> TrainState:
    env = setup.env
    key, key_env, key_policy, key_value = jax.random.split(key, 4)
    obs0 = jnp.zeros((1, env.observation_size))
    params = Params(setup.policy.init(key_policy, obs0), setup.value.init(key_value, obs0))
    return TrainState(
        params=params,
        opt_state=setup.optimizer.init(params),
        obs_stats=normalizer.init(env.observation_size),
        env_state=rollout.reset(env, key_env, setup.cfg.num_envs),
        key=key,
        env_steps=jnp.zeros((), jnp.int32),
        updates=jnp.zeros((), jnp.int32),
    )


def _train_chunk(setup: _Setup, ts: TrainState, iterations: int) -> tuple[TrainState, dict]:
    ts, metrics = jax.lax.scan(functools.partial(_iteration, setup), ts, None, length=iterations)
    return ts, rollout.summarise(metrics)


def _mean(setup: _Setup, ts: TrainState, obs: jax.Array) -> jax.Array:
    return setup.policy.apply(ts.params.policy, _observe(setup, ts.obs_stats, obs))[0]


def _policy(setup: _Setup, ts: TrainState, obs: jax.Array) -> jax.Array:
    return jnp.clip(_mean(setup, ts, obs), -1.0, 1.0)


def unclipped_policy(learner: Learner, ts: TrainState, obs: jax.Array) -> jax.Array:
    """The policy's mean before `Learner.policy` clips it to [-1, 1] (a mean far past the bound acts as
    the bound, and its samples give the surrogate no gradient back; see `bound_coef`)."""
    return _mean(learner.policy.args[0], ts, obs)


def make(cfg: PPOConfig, env: Env, network: str = "default") -> Learner:
    """A PPO learner for `env`."""
    hidden, activation = networks.NETWORKS[network]
    # the adaptive rate lives in the optimiser's state (checkpointed with it); a fixed one is a constant
    adam = optax.inject_hyperparams(optax.adam) if cfg.desired_kl > 0 else optax.adam
    setup = _Setup(
        cfg=cfg,
        env=env,
        policy=networks.GaussianPolicy(hidden, env.action_size, activation, cfg.init_log_std, cfg.state_dependent_std),
        value=networks.MLP(hidden, 1, activation),
        optimizer=optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), adam(cfg.learning_rate)),
    )
    steps_per_iteration = cfg.num_envs * cfg.unroll_length
    total_iterations = cfg.total_steps // steps_per_iteration
    if total_iterations < 1:
        raise ValueError(
            f"algo.total_steps={cfg.total_steps} is less than one PPO iteration of {steps_per_iteration} environment "
            f"steps (algo.num_envs x algo.unroll_length); need algo.total_steps >= {steps_per_iteration}"
        )
    chunks = min(cfg.num_chunks, total_iterations)
    return Learner(
        init=functools.partial(_init, setup),
        train=functools.partial(_train_chunk, setup),
        policy=functools.partial(_policy, setup),
        steps_per_iteration=steps_per_iteration,
        iterations=total_iterations // chunks * chunks,  # whole chunks: one program
        num_chunks=chunks,
        num_envs=cfg.num_envs,
        batch_fields=("env_state",),
    )
