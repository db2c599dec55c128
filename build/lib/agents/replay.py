"""A fixed-capacity ring buffer of transitions that lives on the device.

Insertion writes a batch at a moving index with `dynamic_update_slice` (the buffer is never
shifted); sampling is uniform over the filled part. The capacity is a multiple of the insert batch,
so a batch never wraps around the end.
"""

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp


class ReplayBuffer(NamedTuple):
    data: Any  # pytree of [capacity, ...] arrays
    index: jax.Array  # [] next row to write
    size: jax.Array  # [] rows filled


def init(example: Any, capacity: int) -> ReplayBuffer:
    """An empty buffer for transitions shaped like `example` (one transition, no batch axis)."""
    data = jax.tree.map(lambda x: jnp.zeros((capacity, *jnp.shape(x)), jnp.asarray(x).dtype), example)
    return ReplayBuffer(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def capacity(buffer: ReplayBuffer) -> int:
    return jax.tree.leaves(buffer.data)[0].shape[0]


def add(buffer: ReplayBuffer, batch: Any) -> ReplayBuffer:
    """Write a batch `[B, ...]` at the ring index; B must divide the capacity."""
    n = jax.tree.leaves(batch)[0].shape[0]
    cap = capacity(buffer)
    if cap % n:
        raise ValueError(f"replay capacity {cap} is not a multiple of the insert batch {n}")
    data = jax.tree.map(
        lambda store, x: jax.lax.dynamic_update_slice_in_dim(store, x.astype(store.dtype), buffer.index, 0),
        buffer.data,
        batch,
    )
    return ReplayBuffer(data, (buffer.index + n) % cap, jnp.minimum(buffer.size + n, cap))


def sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> Any:
    """`batch_size` transitions drawn uniformly (with replacement) from the filled rows."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    return jax.tree.map(lambda store: store[idx], buffer.data)
