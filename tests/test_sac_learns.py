"""A short SAC run on an easy reach setting beats a uniform random policy on the same episodes."""

import jax
import numpy as np

from agents import sac
from agents.evaluation import evaluate
from envs.panda.reach import PandaReach, ReachConfig


def test_short_sac_run_improves_over_random():
    env = PandaReach(ReachConfig(max_speed=1.0, distance_threshold=0.1, max_steps=30))
    cfg = sac.SACConfig(
        total_steps=16_000, num_envs=16, learning_starts=1_000, grad_updates_per_step=2, batch_size=128, num_chunks=1
    )
    learner = sac.make(cfg, env)
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    state, metrics = jax.jit(learner.train, static_argnums=1)(state, learner.iterations)
    assert np.isfinite(float(metrics["critic_loss"]))

    key, n = jax.random.PRNGKey(123), 128
    trained = jax.jit(lambda s, k: evaluate(env, lambda obs, _: learner.policy(s, obs), k, n, env.episode_length))
    random = jax.jit(
        lambda k: evaluate(env, lambda obs, k: jax.random.uniform(k, (n, 7), minval=-1, maxval=1), k, n, 30)
    )
    ours = float(np.mean(trained(state, key)["success"]))
    theirs = float(np.mean(random(key)["success"]))
    assert ours >= 2 * theirs and ours >= theirs + 0.15, (ours, theirs)
