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

Over several processes (one controller a host) every process runs the same program on its own
devices' part of the global arrays; each process computes what it needs from its own local copies
(an env's model and empty data live on its own first device), and only `primary()` (process 0)
writes a run's files; every process takes part in the orbax checkpoints, which save and restore
each process' shards. `fetch` reads a result to the host whatever its layout.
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
    if jax.process_count() > 1 and n < available:
        raise ValueError(
            f"devices={n} on {jax.process_count()} processes: a run over several processes uses every device "
            f"of every process ({available}); pass devices=all"
        )
    return n


def primary() -> bool:
    """Whether this process writes the files of a run or a table (process 0; the only one without
    the distributed runtime)."""
    return jax.process_index() == 0


def console():
    """The rich console on stderr that commands print their progress to: silent on every process but
    `primary()`, so a run over several processes says each thing once."""
    from rich.console import Console

    return Console(stderr=True, quiet=not primary())


def barrier(name: str) -> None:
    """Wait until every process reaches the barrier `name` (nothing with one process)."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def fetch(tree):
    """`jax.device_get`, for arrays spread over several processes too (gathered to every process)."""

    def one(x):
        if isinstance(x, jax.Array) and not x.is_fully_addressable and not x.is_fully_replicated:
            from jax.experimental import multihost_utils

            return np.asarray(multihost_utils.process_allgather(x, tiled=True))
        return jax.device_get(x)

    return jax.tree.map(one, tree)


def put(tree, shardings):
    """`jax.device_put(tree, shardings)`; over several processes, from each process' own copy of the
    whole tree (a fresh or restored state on its own device), each process placing its own shards."""
    if jax.process_count() == 1:
        return jax.device_put(tree, shardings)

    def one(x, sharding):
        if isinstance(x, jax.Array) and not x.is_fully_addressable:  # a global array already
            return jax.device_put(x, sharding)
        host = np.asarray(jax.device_get(x))
        return jax.make_array_from_callback(host.shape, sharding, lambda index: host[index])

    return jax.tree.map(one, tree, shardings)


def make_mesh(n: int) -> Mesh:
    return Mesh(np.array(jax.devices()[:n]), ("batch",))


def shardings(tree, mesh: Mesh, batched, lanes: int | None = None):
    """A NamedSharding per leaf; `batched`: `tree`'s structure with a bool a leaf, whether it carries a
    batch axis (declared by its owner, never guessed from a length: a 256-wide layer beside 256 envs
    stays whole). Without `lanes`: a batch leaf is split along axis 0, the rest replicated. With a
    leading axis of `lanes` lanes (seeds, cells): whole lanes per device where the device count divides
    `lanes`, else each batch leaf split along axis 1."""
    n = mesh.devices.size
    whole = NamedSharding(mesh, PartitionSpec())
    first, second = NamedSharding(mesh, PartitionSpec("batch")), NamedSharding(mesh, PartitionSpec(None, "batch"))

    def one(leaf, batch: bool):
        shape = getattr(leaf, "shape", ())
        if lanes is None:
            return first if batch and len(shape) >= 1 and shape[0] % n == 0 else whole
        if lanes % n == 0:
            return first if len(shape) >= 1 and shape[0] == lanes else whole
        return second if batch and len(shape) >= 2 and shape[1] % n == 0 else whole

    return jax.tree.map(one, tree, batched)


def shard_batch(tree, n: int):
    """Put a batch (leading axis) of planning problems or keys on `n` devices, split along that axis."""
    mesh = make_mesh(n)
    return put(tree, shardings(tree, mesh, jax.tree.map(lambda x: np.ndim(x) >= 1, tree)))
