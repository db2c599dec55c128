"""brax both ways: our Panda env under brax's own PPO and SAC trainers; our agents on a brax env."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents import ppo
from envs.brax_env import BraxConfig, BraxEnv
from envs.panda.reach import PandaReach, ReachConfig
from mjxrl import brax_compat

brax_compat.install()


@pytest.mark.slow
def test_brax_ppo_trains_our_panda_env():
    from brax.training.agents.ppo import train as brax_ppo

    env = PandaReach(ReachConfig(max_steps=20))
    progress = []
    make_policy, params, metrics = brax_ppo.train(
        environment=env,
        num_timesteps=2_000,
        episode_length=env.episode_length,
        num_envs=16,
        batch_size=8,
        num_minibatches=2,
        unroll_length=5,
        num_updates_per_batch=1,
        num_evals=2,
        num_eval_envs=16,
        seed=0,
        progress_fn=lambda step, m: progress.append((step, m)),
    )
    assert progress and progress[-1][0] >= 2_000
    assert np.isfinite(float(metrics["eval/episode_reward"]))
    assert "eval/episode_success" in metrics, "our env's metrics reach brax's evaluator"
    action, _ = make_policy(params, deterministic=True)(env.reset(jax.random.PRNGKey(0)).obs, jax.random.PRNGKey(1))
    assert action.shape == (7,)


@pytest.mark.slow
def test_brax_sac_trains_our_panda_env():
    from brax.training.agents.sac import train as brax_sac

    env = PandaReach(ReachConfig(max_steps=20))
    _, _, metrics = brax_sac.train(
        environment=env,
        num_timesteps=1_000,
        episode_length=env.episode_length,
        num_envs=8,
        batch_size=32,
        min_replay_size=200,
        max_replay_size=2_000,
        grad_updates_per_step=1,
        num_evals=2,
        num_eval_envs=8,
        seed=0,
    )
    assert np.isfinite(float(metrics["eval/episode_reward"]))


def test_our_agents_train_on_a_brax_env():
    env = BraxEnv(BraxConfig(env_name="inverted_pendulum", episode_length=50))
    assert env.observation_size == 4 and env.action_size == 1
    learner = ppo.make(ppo.PPOConfig(total_steps=1_024, num_envs=16, unroll_length=16, num_chunks=2), env)
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    state, metrics = jax.jit(learner.train, static_argnums=1)(state, learner.chunk_iterations)
    assert np.isfinite(float(metrics["episode"]["return"])) and float(metrics["episodes"]) > 0
    assert learner.policy(state, jnp.zeros((3, 4))).shape == (3, 1)
