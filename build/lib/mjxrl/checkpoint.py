"""Orbax checkpoints of the full training state, with fallback past unreadable ones."""

import logging
import math
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import orbax.checkpoint as ocp

log = logging.getLogger(__name__)


class Checkpointer:
    """Saves `(state, meta)` at a step; restores the newest readable checkpoint.

    `state` is any pytree of arrays (an agent's whole training state: parameters, targets, optimiser
    states, normaliser, replay buffer, environment states, RNG keys, counters); `meta` is JSON (the
    resolved config, the chunk index, wall time). Saving is asynchronous; orbax commits a
    checkpoint only once it is complete, so a crash mid-save leaves the previous ones intact.
    """

    def __init__(self, directory: Path, keep: int = 2, create: bool = True, alone: bool = False):
        """`alone`: this process reads by itself, its peers (over several processes) doing other work; a
        run's training saves and restores with every process."""
        extra = {}
        if alone and jax.process_count() > 1:
            me = jax.process_index()
            extra["multiprocessing_options"] = ocp.options.MultiprocessingOptions(
                primary_host=me, active_processes={me}, barrier_sync_key_prefix=f"mjxrl-alone-{me}"
            )
        options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=create, **extra)
        self.directory = Path(directory).absolute()
        self._manager = ocp.CheckpointManager(self.directory, options=options, item_names=("state", "meta"))

    def save(self, step: int, state: Any, meta: dict) -> None:
        args = ocp.args.Composite(state=ocp.args.StandardSave(_pack(state)), meta=ocp.args.JsonSave(meta))
        self._manager.save(step, args=args)

    def steps(self) -> list[int]:
        return sorted(self._manager.all_steps())

    def restore(self, template: Any, at_most: int | None = None) -> tuple[Any, dict, int] | None:
        """(state, meta, step) of the newest checkpoint that reads back (of those at step `at_most` or
        before, if given), or None if there is none.

        `template` is a pytree of arrays or `jax.ShapeDtypeStruct`s shaped like the saved state.
        """
        for step in reversed(self.steps()):
            if at_most is not None and step > at_most:
                continue
            restored, why = None, None
            # as saved first (a sharded state back onto its devices); failing that, onto this process'
            # device (a checkpoint written on a GPU, read on a CPU). Over several processes, onto each
            # process' own device at once: the saved devices may be another process' (the caller lays
            # the whole state out over the processes' devices)
            here = jax.tree.map(_here, template)
            for target in (template, here) if jax.process_count() == 1 else (here,):
                args = ocp.args.Composite(state=ocp.args.StandardRestore(_pack(target)), meta=ocp.args.JsonRestore())
                try:
                    restored = self._manager.restore(step, args=args)
                    break
                except Exception as e:  # a partial or corrupt checkpoint: fall back to the previous one
                    why = why or (str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__)
            if restored is None:
                log.warning("checkpoint %d in %s is unreadable (%s); trying an older one", step, self.directory, why)
                continue
            return _unpack(template, restored.state), restored.meta, step
        return None

    def close(self) -> None:
        self._manager.wait_until_finished()
        self._manager.close()


# Orbax refuses arrays of size zero (MJX data carries several, e.g. `act` of an arm without
# activations). A state is saved as a flat {index: leaf} dict of its non-empty leaves; the empty
# ones are rebuilt from the template on restore.


def _pack(tree: Any) -> dict:
    leaves = jax.tree.leaves(tree)
    return {f"{i:05d}": leaf for i, leaf in enumerate(leaves) if _size(leaf) > 0}


def _unpack(template: Any, packed: dict) -> Any:
    leaves, treedef = jax.tree.flatten(template)
    out = [
        packed[f"{i:05d}"] if _size(leaf) > 0 else jnp.zeros(leaf.shape, leaf.dtype) for i, leaf in enumerate(leaves)
    ]
    return jax.tree.unflatten(treedef, out)


def _here(leaf: Any) -> Any:
    """A shape-only leaf placed on this process' first device. Without a placement orbax restores each
    array onto the devices it was saved from, so a checkpoint written on a GPU would not read on a CPU."""
    if isinstance(leaf, jax.ShapeDtypeStruct) and leaf.sharding is None:
        here = jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
        return jax.ShapeDtypeStruct(leaf.shape, leaf.dtype, sharding=here, weak_type=leaf.weak_type)
    return leaf


def _size(leaf: Any) -> int:
    return math.prod(getattr(leaf, "shape", ()))
