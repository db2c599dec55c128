"""Many problems in batches whose compiled call fits a memory budget (XLA's own memory analysis).

A planner's working memory grows with its batch: PRM checks `edge_chunk x neighbours x
radius_samples` configurations of every problem at once (about 55 MB a problem at the defaults, 14 GB
for 256), RRT about 5 MB. `solve_batches` compiles `solve` for the largest batch allowed, asks XLA how
many bytes the call needs, and where that is over the budget compiles once more for the batch that
fits (equal batches, the last padded by repeating problems, so one program serves them all). Each
problem's result is the same whatever the batch (independent problems). In the `loop` layout (a
CPU's) the problems are split over one thread a core, each running the compiled call on its share
(XLA runs a call in the thread that makes it, so the cores work side by side); the budget is then
shared by the threads' calls.
"""

import math
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from planners.sampling import solve
from planners.sampling.core import PlannerConfig, Problem

GIB = 2**30
CPU_BUDGET_GB = 4.0  # a CPU's default budget a call: with the process itself, under 8 GB
ACCELERATOR_SHARE = 0.5  # an accelerator's default budget: this share of its memory
CALLS_A_THREAD = 8  # the loop layout's calls a thread at the least (progress between them)


class Fitted(NamedTuple):
    compiled: Callable  # (problems [size], keys [size]) -> Result
    size: int  # problems a call
    bytes: int  # XLA's estimate of a call's memory (arguments, outputs, temporaries); 0: not known
    compile_seconds: float


def budget_bytes(gb: float | None = None) -> int:
    """Bytes one planning call may use: `gb` GiB where given, else 4 GiB on a CPU and half an
    accelerator's memory."""
    if gb is not None:
        return int(gb * GIB)
    device = jax.local_devices()[0]
    if device.platform == "cpu":
        return int(CPU_BUDGET_GB * GIB)
    limit = (device.memory_stats() or {}).get("bytes_limit")
    return int(ACCELERATOR_SHARE * limit) if limit else int(16 * GIB)


def _call_bytes(compiled) -> int:
    try:
        m = compiled.memory_analysis()
    except Exception:  # noqa: BLE001 (a backend without the analysis)
        return 0
    if m is None:
        return 0
    return int(m.temp_size_in_bytes + m.argument_size_in_bytes + m.output_size_in_bytes)


def _shapes(tree, size: int):
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct((size, *x.shape[1:]), x.dtype), tree)


def fit(
    name: str, problems: Problem, keys: jax.Array, cfg: PlannerConfig, budget: int, most: int | None = None
) -> Fitted:
    """`solve` compiled for the largest batch (at most `most`, at most the problems there are) whose call
    XLA says fits `budget` bytes; one problem a call at the least."""
    n = int(keys.shape[0])
    size = n if most is None else max(1, min(n, most))
    tick = time.perf_counter()
    for _ in range(3):
        compiled = solve.lower(name, _shapes(problems, size), _shapes(keys, size), cfg).compile()
        used = _call_bytes(compiled)
        if used <= budget or size == 1:
            break
        fits = max(1, int(budget / (used / size)))  # a call's memory grows with its batch, the whole of it
        size = math.ceil(n / math.ceil(n / fits))  # equal batches of at most `fits`
    return Fitted(compiled, size, used, time.perf_counter() - tick)


def solve_batches(
    name: str,
    problems: Problem,
    keys: jax.Array,
    cfg: PlannerConfig,
    budget: int,
    most: int | None = None,
    progress: Callable[[int, int], None] | None = None,
):
    """(`solve`'s result for every problem as NumPy arrays, the `Fitted` call, seconds of the calls):
    the problems in batches from `fit`; `progress(done, total)` after each (and with 0 before the first)."""
    n = int(keys.shape[0])
    if progress is not None:
        progress(0, n)
    threads = cores() if cfg.resolved(jax.default_backend()).layout == "loop" else 1
    threads = min(threads, n)
    if threads > 1:  # the loop layout: small calls cost nothing more, and show progress
        share = math.ceil(n / (threads * CALLS_A_THREAD))
        most = share if most is None else min(most, share)
    fitted = fit(name, problems, keys, cfg, budget // threads, most)
    starts = list(range(0, n, fitted.size))

    def call(lo):
        index = jnp.arange(lo, lo + fitted.size) % n
        batch = jax.tree.map(lambda x: jnp.take(x, index, axis=0), (problems, keys))
        out = jax.device_get(fitted.compiled(*batch))
        return jax.tree.map(lambda x: np.asarray(x)[: min(n, lo + fitted.size) - lo], out)

    tick = time.perf_counter()
    pool = ThreadPoolExecutor(threads)
    try:
        parts = []
        for lo, part in zip(starts, pool.map(call, starts), strict=True):  # in order, as each is done
            parts.append(part)
            if progress is not None:
                progress(min(n, lo + fitted.size), n)
    finally:  # an interrupt waits for no call that has not started
        pool.shutdown(wait=False, cancel_futures=True)
    seconds = time.perf_counter() - tick
    result = jax.tree.map(lambda *xs: np.concatenate(xs), *parts)
    return result, fitted, seconds


def cores() -> int:
    """The CPU cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)
