"""Running whole episodes of a policy on a batch of envs: the one rollout of evaluation, videos,
primitive tables and navigation (training steps through `agents.rollout`, which also resets).

`policy(obs [B, obs_dim], key) -> action [B, A]`; a deterministic policy ignores the key.
"""

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State

from envs.base import Protocol, check_sizes

Policy = Callable[[jax.Array, jax.Array], jax.Array]


def as_argument(act: Callable) -> jax.tree_util.Partial:
    """`act` as a pytree a jitted program can take as an argument: a `jax.tree_util.Partial` as it is
    (its bound arrays, the weights, become the program's inputs), any other callable wrapped whole."""
    return act if isinstance(act, jax.tree_util.Partial) else jax.tree_util.Partial(act)


def run(
    env: Env,
    policy: Policy,
    state: State,
    key: jax.Array,
    length: int,
    trace: Callable[[State], object] | None = None,
) -> tuple[dict[str, jax.Array], object]:
    """Step the batched episodes that start at `state` for `length` steps.

    Returns (final, traced): `final` holds every metric of each episode at its first `done` (`[B]`
    each; the last step's where an episode did not end), `traced` the pytree `trace(state)` after every
    step, `[B, length, ...]` (None without `trace`). Episodes are not reset: after `done` an env keeps
    stepping, unrecorded.
    """
    finished = jnp.zeros(state.obs.shape[0], bool)

    def body(carry, key):
        state, finished, final = carry
        state = jax.vmap(env.step)(state, policy(state.obs, key))
        live = ~finished
        final = {k: jnp.where(live, state.metrics[k], final[k]) for k in final}
        return (state, finished | (state.done > 0), final), (None if trace is None else trace(state))

    carry = (state, finished, dict(state.metrics))
    (_, _, final), traced = jax.lax.scan(body, carry, jax.random.split(key, length))
    if trace is not None:
        traced = jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), traced)
    return final, traced


def evaluate(env: Env, policy: Policy, key: jax.Array, num_episodes: int) -> dict[str, jax.Array]:
    """`num_episodes` fresh episodes (reset from `key`) of at most `env.episode_bound` steps; `run`'s final metrics."""
    state = jax.vmap(env.reset)(jax.random.split(key, num_episodes))
    return run(env, policy, state, jax.random.fold_in(key, 1), env.episode_bound)[0]


@dataclasses.dataclass(frozen=True)
class Sizes:
    """The generic protocol's sizes (`protocol.*` keys)."""

    runs: int = 100  # episodes

    def __post_init__(self):
        check_sizes(self)


def _generic_evaluate(env, act, sizes: Sizes, seed: int, progress=None) -> dict:
    """`sizes.runs` fresh episodes from `seed`: the mean of every episode metric."""
    if progress is not None:
        progress("episodes", 0, sizes.runs)
    final = jax.device_get(
        jax.jit(lambda k: evaluate(env, lambda obs, _: act(obs), k, sizes.runs))(jax.random.PRNGKey(seed))
    )
    if progress is not None:
        progress("episodes", sizes.runs, sizes.runs)
    out = {"episodes": sizes.runs, **{f"mean_{k}": float(jnp.mean(v)) for k, v in final.items()}}
    if "success" in final:
        out["success_rate"] = float(jnp.mean(final["success"] > 0))
    return out


def _generic_starts(env, sizes: Sizes, seed: int, k: int):
    return jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(seed), k))


def _generic_summary(result: dict) -> str:
    return f"mean return {result.get('mean_return', float('nan')):.3f}"


# The protocol of an env that registers none: episodes and the means of their metrics.
GENERIC = Protocol(
    "episodes",
    Sizes,
    _generic_evaluate,
    _generic_starts,
    lambda config, sizes: [("episodes", sizes.runs)],
    {},
    lambda config, sizes: f"{sizes.runs} episodes",
    _generic_summary,
)
