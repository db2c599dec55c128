"""Data-parallel runs over a mesh of devices with `jax.sharding`: one program for 1..N devices.

`devices=all` (or a count) puts the training state on a one-axis mesh `("batch",)` of the local
devices (all processes' devices after `jax.distributed.initialize()`, which `mjxrl.runtime` calls
under `MJXRL_DISTRIBUTED=1`): every
leaf whose leading axis is the batch of environments or the replay buffer's capacity is split along
that axis, everything else (parameters, optimiser states, normaliser, keys, counters) is replicated.
The agents' jitted chunks then run as one SPMD program: XLA partitions the rollouts and buffer work
by the batch axis and inserts the all-reduces that average the gradients, so the sharded run
computes what the one-device run with the same global batch computes. With one device nothing
changes. Batched planning is split the same way (`shard_batch`).
"""

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec


def device_count(spec: str) -> int:
    """Devices named by `devices=` ("all" or a count), checked against those present."""
    available = jax.device_count()
    if spec == "all":
        return available
    try:
        n = int(spec)
    except ValueError:
        raise ValueError(f"devices must be 'all' or a positive count, got {spec!r}") from None
    if not 1 <= n <= available:
        raise ValueError(f"devices={n} but {available} device(s) are present")
    return n


def make_mesh(n: int) -> Mesh:
    return Mesh(np.array(jax.devices()[:n]), ("batch",))


def shardings(tree, mesh: Mesh, batch_sizes: set[int], lanes: int | None = None):
    """A NamedSharding per leaf. Without `lanes`: split along axis 0 when its length is one of
    `batch_sizes`, else replicated. With a leading axis of `lanes` lanes (seeds, cells): whole lanes per
    device where the device count divides `lanes`, else split along axis 1 as above."""
    n = mesh.devices.size
    whole = NamedSharding(mesh, PartitionSpec())
    first, second = NamedSharding(mesh, PartitionSpec("batch")), NamedSharding(mesh, PartitionSpec(None, "batch"))

    def one(leaf):
        shape = getattr(leaf, "shape", ())
        if lanes is None:
            return first if len(shape) >= 1 and shape[0] in batch_sizes and shape[0] % n == 0 else whole
        if lanes % n == 0:
            return first if len(shape) >= 1 and shape[0] == lanes else whole
        return second if len(shape) >= 2 and shape[1] in batch_sizes and shape[1] % n == 0 else whole

    return jax.tree.map(one, tree)


def shard_batch(tree, n: int):
    """Put a batch (leading axis) of planning problems or keys on `n` devices, split along that axis."""
    mesh = make_mesh(n)
    lengths = {int(np.shape(x)[0]) for x in jax.tree.leaves(tree) if np.ndim(x) >= 1}
    return jax.device_put(tree, shardings(tree, mesh, lengths))
