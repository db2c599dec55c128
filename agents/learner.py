"""What every agent hands to the training driver."""

from collections.abc import Callable
from typing import Any, NamedTuple

import jax


class Learner(NamedTuple):
    """Pure functions of an agent's explicit training state.

    init:   key -> state, with the environments reset (and, for off-policy agents, the replay
            buffer filled with the warm-up steps).
    train:  state -> (state, metrics); one chunk of `chunk_steps` environment steps, jit-able as a whole.
    policy: (state, obs [B, obs_dim]) -> deterministic actions [B, A].
    """

    init: Callable[[jax.Array], Any]
    train: Callable[[Any], tuple[Any, dict[str, jax.Array]]]
    policy: Callable[[Any, jax.Array], jax.Array]
    warmup_steps: int  # environment steps taken by `init`
    chunk_steps: int  # environment steps taken by one `train` call
    num_chunks: int  # `train` calls that make up the run
