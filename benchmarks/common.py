"""What every benchmark script shares: its argument parser, the JSON record's header and writer, timing
after warm-up."""

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax

from mjxrl import runtime

RESULTS = Path(__file__).resolve().parent / "results"  # the shipped figures: written only when named with --out
OUT = Path("outputs") / "benchmarks"  # where a benchmark writes by default
_written: set[Path] = set()  # what this process wrote (it may rewrite those as it goes)


def arguments(doc: str, name: str | None = None) -> argparse.ArgumentParser:
    """Every benchmark's argument parser: its docstring as the help, and the flags all of them share:
    --out DIR (default outputs/benchmarks; `--out benchmarks/results` replaces the shipped figures),
    --name (the JSON's stem) and --overwrite (replace a JSON this invocation did not write)."""
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=OUT, help="directory of the JSON (default %(default)s)")
    p.add_argument("--name", default=name, help="the JSON's name (default %(default)s)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing JSON of that name")
    return p


def header(name: str) -> dict:
    """A results file's header: the benchmark, the command, the date, the device and the versions."""
    return {"benchmark": name, **runtime.provenance()}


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


def writable(name: str, out_dir: Path | None = None, overwrite: bool = False) -> Path:
    """`out_dir/name.json`, where `write` may write it; else one line and exit 2 (a long benchmark
    asks before it runs, not after)."""
    path = (Path(out_dir) if out_dir else OUT) / f"{name}.json"
    if path.exists() and path.resolve() not in _written and not overwrite:
        print(f"error: {path} exists; pass --overwrite to replace it, or --out DIR / --name NAME", file=sys.stderr)
        sys.exit(2)
    return path


def write(name: str, record: dict, out_dir: Path | None = None, overwrite: bool = False) -> Path:
    """`out_dir/name.json` (default outputs/benchmarks), written whole (a temporary file renamed); a
    file this process did not write is refused (one line, exit 2) unless `overwrite`."""
    out_dir = Path(out_dir) if out_dir else OUT
    path = writable(name, out_dir, overwrite)
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}")  # whole or not at all: a reader never sees half a file
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    tmp.replace(path)
    _written.add(path.resolve())
    return path


def require(module: str, extra: str, why: str) -> None:
    """Exit with one line (status 2) when an optional package a benchmark needs is not installed."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        print(f"error: {why} needs the package '{module}': pip install -e '.[{extra}]'", file=sys.stderr)
        sys.exit(2)
