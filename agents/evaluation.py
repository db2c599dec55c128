"""Deterministic evaluation: one episode per environment, metrics of each finished episode."""

from collections.abc import Callable

import jax
import jax.numpy as jnp
from brax.envs.base import Env

from agents import rollout


def evaluate(
    env: Env,
    policy: Callable[[jax.Array, jax.Array], jax.Array],
    key: jax.Array,
    num_episodes: int,
    episode_length: int,
) -> dict[str, jax.Array]:
    """Run `num_episodes` episodes of at most `episode_length` steps with `policy(obs [B, obs_dim], key) -> [B, A]`.

    Returns per-episode arrays `[num_episodes]`: the return, and each metric the environment reports
    (success, steps, JD, CD, OC for the Panda), taken at the episode's first `done`.
    """
    return run_episodes(env, policy, rollout.reset(env, key, num_episodes), jax.random.fold_in(key, 1), episode_length)


def run_episodes(
    env: Env,
    policy: Callable[[jax.Array, jax.Array], jax.Array],
    state,
    key: jax.Array,
    episode_length: int,
) -> dict[str, jax.Array]:
    """Run the batched episodes that start at `state`; per-episode metrics at each one's first `done`."""
    num_episodes = state.obs.shape[0]
    record = dict(state.metrics)
    record["return"] = jnp.zeros(num_episodes)
    finished = jnp.zeros(num_episodes, bool)

    def body(carry, key):
        state, finished, record = carry
        state = jax.vmap(env.step)(state, policy(state.obs, key))
        live = ~finished
        metrics = dict(state.metrics)
        metrics["return"] = record["return"] + state.reward * live
        record = {k: jnp.where(live, metrics[k], record[k]) for k in record}
        return (state, finished | (state.done > 0), record), None

    (_, _, record), _ = jax.lax.scan(body, (state, finished, record), jax.random.split(key, episode_length))
    return record
