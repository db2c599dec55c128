"""What every agent hands to the training driver."""

from collections.abc import Callable
from typing import Any, NamedTuple

import jax


class Learner(NamedTuple):
    """Pure functions of an agent's explicit training state.

    init:   key -> state, with the environments reset (no env step: an off-policy agent's warm-up
            runs inside its first training iterations).
    train:  (state, iterations) -> (state, metrics): `iterations` training iterations as one
            `lax.scan` (`iterations` is static), jit-able as a whole. An iteration is a pure
            function of the state, so a run cut into chunks of any sizes ends in the same state.
    policy: (state, obs [B, obs_dim]) -> deterministic actions [B, A].
    """

    init: Callable[[jax.Array], Any]
    train: Callable[[Any, int], tuple[Any, dict[str, jax.Array]]]
    policy: Callable[[Any, jax.Array], jax.Array]
    steps_per_iteration: int  # environment steps of one training iteration
    iterations: int  # training iterations of the whole run
    num_chunks: int  # the run is shown, logged and checkpointed in this many chunks
    num_envs: int  # environments stepped together (a devices=N run splits them)
    # the fields of the state (a NamedTuple) whose every array leaf has the batch axis first (the envs, the
    # replay rows): a mesh of devices splits exactly those; parameters and optimiser state are replicated
    batch_fields: tuple[str, ...]
    # keys of the algorithm's config that may change when a run is resumed (they change no shape)
    resumable: tuple[str, ...] = ("total_steps", "num_chunks")

    @property
    def total_steps(self) -> int:
        return self.iterations * self.steps_per_iteration

    @property
    def chunk_iterations(self) -> int:
        return -(-self.iterations // self.num_chunks)

    def iterations_done(self, env_steps: int) -> int:
        return int(env_steps) // self.steps_per_iteration

    def batched(self, state) -> Any:
        """`state`'s tree with a bool a leaf: whether it carries the batch axis (`batch_fields`)."""
        return type(state)(
            *(jax.tree.map(lambda _, f=f: f in self.batch_fields, getattr(state, f)) for f in state._fields)
        )
