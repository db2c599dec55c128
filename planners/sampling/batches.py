"""Many problems in batches whose compiled call fits a memory budget (XLA's own memory analysis).

A planner's working memory grows with its batch: PRM checks `edge_chunk x neighbours x
radius_samples` configurations of every problem at once (about 55 MB a problem at the defaults, 14 GB
for 256), RRT about 5 MB. `solve_batches` compiles `solve` for the largest batch allowed, asks XLA how
many bytes the call needs, and where that is over the budget compiles once more for the batch that
fits (equal batches, the last padded by repeating problems, so one program serves them all). Each
problem's result is the same whatever the batch (`jax.vmap` over independent problems).
"""

import math
import time
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from planners.sampling import solve
from planners.sampling.core import PlannerConfig, Problem

GIB = 2**30
CPU_BUDGET_GB = 4.0  # a CPU's default budget a call: with the process itself, under 8 GB
ACCELERATOR_SHARE = 0.5  # an accelerator's default budget: this share of its memory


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
    fitted = fit(name, problems, keys, cfg, budget, most)
    parts, seconds = [], 0.0
    for lo in range(0, n, fitted.size):
        hi = min(n, lo + fitted.size)
        index = jnp.arange(lo, lo + fitted.size) % n
        batch = jax.tree.map(lambda x, index=index: jnp.take(x, index, axis=0), (problems, keys))
        tick = time.perf_counter()
        out = jax.device_get(fitted.compiled(*batch))
        seconds += time.perf_counter() - tick
        parts.append(jax.tree.map(lambda x, k=hi - lo: np.asarray(x)[:k], out))
        if progress is not None:
            progress(hi, n)
    result = jax.tree.map(lambda *xs: np.concatenate(xs), *parts)
    return result, fitted, seconds
