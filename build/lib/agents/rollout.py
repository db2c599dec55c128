"""Stepping a batch of brax-API environments, with fresh random resets at episode ends."""

from typing import NamedTuple

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State


class Transition(NamedTuple):
    """One batch of transitions, `[B, ...]` each."""

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array  # the true next observation, also at episode ends
    terminal: jax.Array  # 1 where the episode ended by termination: no bootstrapping
    done: jax.Array  # 1 where the episode ended (termination or truncation)


def reset(env: Env, key: jax.Array, num_envs: int) -> State:
    """`num_envs` fresh episodes: a batched State `[num_envs, ...]`."""
    return jax.vmap(env.reset)(jax.random.split(key, num_envs))


def _select(mask: jax.Array, new: jax.Array, old: jax.Array) -> jax.Array:
    return jnp.where(mask.reshape(mask.shape + (1,) * (old.ndim - mask.ndim)), new, old)


def reset_slots(num_envs: int) -> int:
    """Fresh states drawn per step for `num_envs` environments (all of them for small batches)."""
    return num_envs if num_envs < 64 else num_envs // 8


def auto_reset(env: Env, state: State, key: jax.Array) -> State:
    """Replace finished episodes of a batched `state` by fresh random ones.

    Unlike brax's AutoResetWrapper, which restores the first state it ever saw, every reset draws a
    new initial state. `reward`, `done` and `metrics` keep the finished step's values, so the caller
    can still read the episode's final metrics.

    For 64 environments or more, only `reset_slots(B)` = B / 8 fresh states are drawn per step and
    scattered into the finished environments; on a step where more than that many finished (all
    episodes timing out together, say), further rounds of B / 8 are drawn until every finished one
    has its own. The reset is traced once, inside that loop: it is the larger part of a rollout
    step's program after the physics, and a branch for each case compiled it twice.
    """
    done = state.done > 0
    num_envs = done.shape[0]
    slots = reset_slots(num_envs)
    parts = (state.pipeline_state, state.obs, state.info)
    if slots >= num_envs:
        fresh = reset(env, key, num_envs)
        pick = lambda new, old: _select(done, new, old)  # noqa: E731
        pipeline_state, obs, info = jax.tree.map(pick, (fresh.pipeline_state, fresh.obs, fresh.info), parts)
        return state.replace(pipeline_state=pipeline_state, obs=obs, info=info)

    rounds = -(-num_envs // slots)
    (order,) = jnp.nonzero(done, size=rounds * slots, fill_value=num_envs)  # num_envs: dropped below

    def draw(i, parts):  # round i fills the finished envs order[i * slots : (i + 1) * slots]
        index = jax.lax.dynamic_slice(order, (i * slots,), (slots,))
        fresh = reset(env, jnp.where(i == 0, key, jax.random.fold_in(key, i)), slots)
        put = lambda new, old: old.at[index].set(new, mode="drop")  # noqa: E731
        return jax.tree.map(put, (fresh.pipeline_state, fresh.obs, fresh.info), parts)

    needed = (jnp.sum(done) + slots - 1) // slots
    pipeline_state, obs, info = jax.lax.fori_loop(0, jnp.maximum(needed, 1), draw, parts)
    return state.replace(pipeline_state=pipeline_state, obs=obs, info=info)


def step(env: Env, state: State, action: jax.Array, key: jax.Array) -> tuple[State, Transition]:
    """Step every environment of `state` with `action: [B, A]`, record, then reset finished ones."""
    next_state = jax.vmap(env.step)(state, action)
    truncation = next_state.info.get("truncation", jnp.zeros_like(next_state.done))
    transition = Transition(
        obs=state.obs,
        action=action,
        reward=next_state.reward,
        next_obs=next_state.obs,
        terminal=next_state.done * (1.0 - truncation),
        done=next_state.done,
    )
    return auto_reset(env, next_state, key), transition


def episode_keys(env: Env, state: State) -> tuple[str, ...]:
    """The metrics logged per finished episode: the env's `episode_metrics` (every metric when it
    declares none), with the return and the length of `envs.base.Task`."""
    declared = getattr(env, "episode_metrics", None)  # brax's own envs, unwrapped, declare none
    keys = tuple(state.metrics) if declared is None else declared
    return tuple(dict.fromkeys(("return", "steps", *keys)))


def episode_sums(env: Env, state: State) -> dict:
    """{"episodes": count, "episode": {metric: sum}} over the episodes that ended at this step."""
    done = state.done
    sums = {k: jnp.sum(done * state.metrics[k]) for k in episode_keys(env, state) if k in state.metrics}
    return {"episodes": jnp.sum(done), "episode": sums}


def summarise(metrics: dict) -> dict:
    """Chunk metrics `[T]` each: per-episode means over the episodes that ended in the chunk (NaN
    when none did: nothing to report, rather than a zero that reads as a failure), other means over T."""
    metrics = dict(metrics)
    episodes = jnp.sum(metrics.pop("episodes"))
    sums = metrics.pop("episode")
    means = {k: jnp.where(episodes > 0, jnp.sum(v) / jnp.maximum(episodes, 1.0), jnp.nan) for k, v in sums.items()}
    return {"episodes": episodes, "episode": means, **jax.tree.map(jnp.mean, metrics)}
