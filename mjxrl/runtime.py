"""Process-wide settings, made by the entry points (`python -m mjxrl.*`, benchmarks, the test suite).

Importing any library module of the project changes nothing global; a program that uses mjxrl as a
library calls `configure()` once, before its first JAX computation, to get the same behaviour as the
commands:
- on a machine without a GPU plugin, XLA's classic CPU emitters (its fusion emitters compile MJX's
  kinematics into kernels three orders of magnitude slower: 1.7 s against 1 ms for 64 Panda arms);
- full float32 matrix products ("highest"): TF32 on recent NVIDIA GPUs perturbs MJX's dynamics and
  has broken MJX training; the networks are small enough that the cost is negligible;
- JAX's persistent compilation cache in `MJXRL_CACHE_DIR` (default `~/.cache/mjxrl/jax`; `none` turns
  it off): a program compiled once (a training chunk, a planner, an evaluation) loads from disk in the
  next process instead of compiling again;
- with `MJXRL_DISTRIBUTED=1`, `jax.distributed.initialize()` for runs over several hosts (the
  coordinator from JAX_COORDINATOR_ADDRESS, JAX_NUM_PROCESSES and JAX_PROCESS_ID, or a cluster's own
  variables, which jax detects).

`provenance()` is what every results file records of the process that wrote it (the command, the
device, the date, the versions): the benchmarks' JSON and the tables' JSON share it.
"""

import datetime
import importlib.util
import os
import platform
import sys
from importlib import metadata
from pathlib import Path

_CPU_FLAG = "--xla_cpu_use_fusion_emitters=false"
_GPU_PLUGINS = ("jax_cuda12_plugin", "jax_cuda13_plugin", "jax_rocm7_plugin")
_done = False


def configure() -> None:
    """Apply the settings above (once; later calls do nothing)."""
    global _done
    if _done:
        return
    _done = True
    if not any(importlib.util.find_spec(p) for p in _GPU_PLUGINS):
        flags = os.environ.get("XLA_FLAGS", "")
        if _CPU_FLAG.split("=")[0] not in flags:
            os.environ["XLA_FLAGS"] = (flags + " " + _CPU_FLAG).strip()
    import jax

    cache = os.environ.get("MJXRL_CACHE_DIR", str(Path.home() / ".cache" / "mjxrl" / "jax"))
    if cache.lower() != "none":
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    if os.environ.get("MJXRL_DISTRIBUTED") == "1":
        jax.distributed.initialize()
    jax.config.update("jax_default_matmul_precision", "highest")


PACKAGES = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "brax", "flax", "optax", "orbax-checkpoint")


def versions() -> dict:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def provenance() -> dict:
    """The command line, the date (UTC), the first device, the device count and the versions."""
    import jax

    device = jax.devices()[0]
    return {
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "device": {"platform": device.platform, "device_kind": device.device_kind, "device_count": jax.device_count()},
        "versions": versions(),
    }
