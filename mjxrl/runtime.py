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
- with `MJXRL_DISTRIBUTED=1`, `jax.distributed.initialize` for runs over several processes and hosts:
  the coordinator from JAX_COORDINATOR_ADDRESS (HOST:PORT), JAX_NUM_PROCESSES and JAX_PROCESS_ID,
  passed to it (this JAX reads only the address itself), or a cluster's own variables, which JAX
  detects (SLURM, Open MPI); a coordinator that does not answer within MJXRL_DISTRIBUTED_TIMEOUT
  seconds (default 60), a missing address or an id not below the count is one line, never a hang.
  On CPUs the processes' collectives go through gloo.

`provenance()` is what every results file records of the process that wrote it (the command, the
device, the date, the versions): the benchmarks' JSON and the tables' JSON share it.
"""

import atexit
import datetime
import importlib.util
import os
import platform
import sys
import threading
from importlib import metadata
from pathlib import Path

_CPU_FLAG = "--xla_cpu_use_fusion_emitters=false"
_GPU_PLUGINS = ("jax_cuda12_plugin", "jax_cuda13_plugin", "jax_rocm7_plugin")
_done = False


def cpu_only() -> bool:
    """Whether this machine has no GPU plugin (JAX computes on the host CPU)."""
    return not any(importlib.util.find_spec(p) for p in _GPU_PLUGINS)


def split_cpu(count: int, single_threaded: bool = False) -> None:
    """On a machine without a GPU plugin, `count` host devices (XLA's
    `--xla_force_host_platform_device_count`), so that work split over devices spreads over the cores
    (a batch of independent lanes: `navigation.make_executor`; a table's programs: the `host_devices`
    of its scale); `single_threaded`: each device's work on one thread
    (`--xla_cpu_multi_thread_eigen=false`): the devices are then the parallelism, and a training
    program split so runs 1.7x as fast on two cores as on one device of two threads. Before
    `configure` and any JAX use."""
    if count > 1 and cpu_only():
        flags = os.environ.get("XLA_FLAGS", "")
        if "--xla_force_host_platform_device_count" not in flags:
            flags = f"{flags} --xla_force_host_platform_device_count={count}"
        if single_threaded and "--xla_cpu_multi_thread_eigen" not in flags:
            flags = f"{flags} --xla_cpu_multi_thread_eigen=false"
        os.environ["XLA_FLAGS"] = flags.strip()


def configure() -> None:
    """Apply the settings above (once; later calls do nothing)."""
    global _done
    if _done:
        return
    _done = True
    if cpu_only():
        flags = os.environ.get("XLA_FLAGS", "")
        if _CPU_FLAG.split("=")[0] not in flags:
            os.environ["XLA_FLAGS"] = (flags + " " + _CPU_FLAG).strip()
    import jax

    cache = os.environ.get("MJXRL_CACHE_DIR", str(Path.home() / ".cache" / "mjxrl" / "jax"))
    if cache.lower() != "none":
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    if os.environ.get("MJXRL_DISTRIBUTED") == "1":
        _initialize_distributed(jax)
    jax.config.update("jax_default_matmul_precision", "highest")


CLUSTERS = ("SLURM_JOB_ID", "OMPI_COMM_WORLD_SIZE")  # variables of the clusters JAX detects by itself


def _initialize_distributed(jax) -> None:
    """`jax.distributed.initialize` from the variables above; a `UsageError` (one line) for what is wrong."""
    from mjxrl.errors import UsageError

    env = os.environ
    address, count, pid = (env.get(f"JAX_{k}") for k in ("COORDINATOR_ADDRESS", "NUM_PROCESSES", "PROCESS_ID"))
    try:
        timeout = int(env.get("MJXRL_DISTRIBUTED_TIMEOUT", "60"))
    except ValueError:
        raise UsageError(
            f"MJXRL_DISTRIBUTED_TIMEOUT must be a whole number of seconds, got {env['MJXRL_DISTRIBUTED_TIMEOUT']!r}"
        ) from None
    # a process that fails or is killed makes the others stop within about the timeout, never hang: our
    # watchdog (`_watch`) says so in one line before JAX's own heartbeat check aborts the process
    # JAX's own wait for the processes to join is longer than ours (`_joined_within`), which names them
    kwargs: dict = {"initialization_timeout": timeout + 30, "heartbeat_timeout_seconds": 2 * timeout + 10}
    kwargs["shutdown_timeout_seconds"] = timeout
    if address is None:
        if not any(k in env for k in CLUSTERS):
            raise UsageError(
                "MJXRL_DISTRIBUTED=1 needs the coordinator: set JAX_COORDINATOR_ADDRESS=HOST:PORT, "
                "JAX_NUM_PROCESSES and JAX_PROCESS_ID, or run under a cluster JAX detects (SLURM, Open MPI)"
            )
    else:
        if ":" not in address:
            raise UsageError(f"JAX_COORDINATOR_ADDRESS must be HOST:PORT, got {address!r}")
        try:
            n, i = int(count), int(pid)
        except (TypeError, ValueError):
            raise UsageError(
                f"JAX_COORDINATOR_ADDRESS={address} needs JAX_NUM_PROCESSES and JAX_PROCESS_ID as whole numbers, "
                f"got {count!r} and {pid!r}"
            ) from None
        if not 0 <= i < n:
            raise UsageError(f"JAX_PROCESS_ID must be in [0, {n}) for JAX_NUM_PROCESSES={n}, got {i}")
        kwargs.update(coordinator_address=address, num_processes=n, process_id=i)
        if i > 0:  # JAX's client aborts the process when the coordinator never answers: ask it first
            _wait_for(address, timeout)
    if not any(importlib.util.find_spec(p) for p in _GPU_PLUGINS):
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    joined = _joined_within(timeout, kwargs.get("num_processes") or env.get("SLURM_NTASKS") or "all")
    try:
        jax.distributed.initialize(**kwargs)
        joined.set()
    except Exception as e:  # noqa: BLE001 (the runtime's errors have no common type)
        joined.set()
        where = f" at {address}" if address else ""
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise UsageError(
            f"the distributed runtime did not start (coordinator{where}, {timeout} s): {first[:200]}"
        ) from None
    if jax.process_count() > 1:
        _watch(jax.process_index(), jax.process_count(), timeout)


def _joined_within(timeout: float, count) -> threading.Event:
    """An event to set once every process has joined; if it is not set within `timeout` s, one line
    saying so ends this process (exit 1): JAX would end it later with a C++ abort that the supervisor
    could only read as a process of the run that failed or was killed."""
    joined = threading.Event()

    def wait() -> None:
        if not joined.wait(timeout):
            pid = os.environ.get("JAX_PROCESS_ID", os.environ.get("SLURM_PROCID", "?"))
            sys.stderr.write(
                f"error: process {pid}: not every one of the run's {count} processes joined within {timeout:g} s "
                "(MJXRL_DISTRIBUTED_TIMEOUT); start each with the same JAX_COORDINATOR_ADDRESS and "
                "JAX_NUM_PROCESSES and its own JAX_PROCESS_ID\n"
            )
            sys.stderr.flush()
            os._exit(1)

    threading.Thread(target=wait, daemon=True, name="join watchdog").start()
    return joined


KV_METHODS = ("key_value_set", "key_value_try_get")


def kv_client():
    """This process' client of the coordinator's key-value store, the one private JAX API the project
    uses (`jax._src.distributed.global_state.client`: JAX has no public one; jax 0.10 and 0.11 tested,
    `tests/test_distributed.py`). A JAX that moved it is one line naming the version, not an
    AttributeError in a thread."""
    try:
        from jax._src import distributed as jax_distributed

        client = jax_distributed.global_state.client
    except (ImportError, AttributeError):
        client = None
    if client is None or not all(callable(getattr(client, m, None)) for m in KV_METHODS):
        import jax

        from mjxrl.errors import UsageError

        raise UsageError(
            f"jax {jax.__version__}: no key-value store client at jax._src.distributed.global_state.client "
            f"(with {', '.join(KV_METHODS)}); the distributed run's heartbeat needs one (jax 0.10-0.11 have it)"
        )
    return client


def _watch(me: int, count: int, timeout: float) -> None:
    """A daemon thread: this process' heartbeat (a counter in the coordinator's key-value store, every
    second), and the others' read. A process whose counter stands still for `timeout` s, or a
    coordinator that no longer answers, ends this one: one line on stderr, exit status 1 (the newest
    checkpoint is what `resume=true` continues from). Without it JAX's runtime aborts the process
    with a C++ stack trace once its own heartbeat check fails."""
    import time

    client = kv_client()
    seen = {i: (None, time.monotonic()) for i in range(count) if i != me}

    from mjxrl.errors import RESUME_HINT

    def stop(message: str) -> None:
        sys.stderr.write(f"error: process {me} of {count}: {message}; stopping ({RESUME_HINT})\n")
        sys.stderr.flush()
        os._exit(1)

    def read(i: int):
        try:
            return client.key_value_try_get(f"mjxrl/alive/{i}")
        except Exception as e:  # noqa: BLE001 (a key not yet set reads NOT_FOUND; anything else fails)
            if "NOT_FOUND" in str(e):
                return None
            raise

    lock, finished = threading.Lock(), []

    def beat() -> None:
        n = 0
        while True:
            n += 1
            with lock:
                if finished:
                    return
                try:
                    client.key_value_set(f"mjxrl/alive/{me}", str(n), allow_overwrite=True)
                    now = time.monotonic()
                    for i, (value, since) in list(seen.items()):
                        current = read(i)
                        if current == "done":  # it ended normally and waits for the others at exit
                            del seen[i]
                        elif current != value:
                            seen[i] = (current, now)
                        elif now - since > timeout:
                            stop(f"process {i} has not answered for {timeout:g} s (killed, crashed or cut off)")
                except Exception as e:  # noqa: BLE001 (the coordinator's process is gone)
                    first = str(e).strip().splitlines()[0][:160] if str(e).strip() else type(e).__name__
                    stop(f"the coordinator (process 0) no longer answers ({first})")
            time.sleep(1.0)

    def done() -> None:  # at exit, before JAX's own shutdown (atexit runs the later registered first)
        with lock:
            finished.append(True)
            try:
                client.key_value_set(f"mjxrl/alive/{me}", "done", allow_overwrite=True)
            except Exception:  # noqa: BLE001 (the coordinator has already gone: nothing to tell)
                pass

    atexit.register(done)
    threading.Thread(target=beat, name="mjxrl-heartbeat", daemon=True).start()


def _wait_for(address: str, timeout: float) -> None:
    """Return once the coordinator at HOST:PORT accepts a connection; a `UsageError` after `timeout` s."""
    import socket
    import time

    from mjxrl.errors import UsageError

    host, _, port = address.rpartition(":")
    deadline = time.monotonic() + timeout
    while True:
        try:
            socket.create_connection((host, int(port)), timeout=1.0).close()
            return
        except (OSError, ValueError):
            if time.monotonic() >= deadline:
                raise UsageError(
                    f"the coordinator at {address} did not answer within {timeout:g} s "
                    "(is process 0 running? MJXRL_DISTRIBUTED_TIMEOUT sets the wait)"
                ) from None
            time.sleep(0.2)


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
