"""What every benchmark script shares: timing after warm-up, and the JSON record's header."""

import datetime
import json
import platform
import sys
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

import jax

RESULTS = Path(__file__).resolve().parent / "results"
PACKAGES = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "brax", "flax", "optax", "orbax-checkpoint")


def device_info() -> dict:
    device = jax.devices()[0]
    return {"platform": device.platform, "device_kind": device.device_kind, "device_count": jax.device_count()}


def versions() -> dict:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def header(name: str) -> dict:
    return {
        "benchmark": name,
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "device": device_info(),
        "versions": versions(),
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
    }


def time_compiled(fn: Callable, *args, repeats: int = 3) -> tuple[float, float, Any]:
    """(compile seconds, best seconds of `repeats` warm calls, last output) of `jax.jit(fn)(*args)`."""
    tick = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - tick
    out = jax.block_until_ready(compiled(*args))  # warm-up
    best = float("inf")
    for _ in range(repeats):
        tick = time.perf_counter()
        out = jax.block_until_ready(compiled(*args))
        best = min(best, time.perf_counter() - tick)
    return compile_s, best, out


def write(name: str, record: dict, out_dir: Path | None = None) -> Path:
    out_dir = Path(out_dir) if out_dir else RESULTS
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}.json"
    path.write_text(json.dumps(record, indent=2) + "\n")
    return path


def require(module: str, extra: str, why: str) -> None:
    """Exit with one line (status 2) when an optional package a benchmark needs is not installed."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        print(f"error: {why} needs the package '{module}': pip install -e '.[{extra}]'", file=sys.stderr)
        sys.exit(2)
