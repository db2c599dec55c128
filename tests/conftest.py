"""Shared, compiled-once pieces of the test suite."""

import atexit
import dataclasses
import fcntl
import os
import shutil
import tempfile

# Videos render headless through EGL (Mesa's on a CPU machine); set before mujoco is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")
# The suite's programs are small, and most of its time is XLA compiling them: at XLA's lowest backend
# optimisation level a program compiles in about two thirds of the time and runs 2-4 times slower. The
# tests that run long programs (the learning tests) ask for the full level (the `optimized` fixture).
# Set before JAX is imported, so that the commands the tests start as subprocesses inherit it.
os.environ.setdefault("JAX_DISABLE_MOST_OPTIMIZATIONS", "1")

import jax
import jax.numpy as jnp
import pytest

from mjxrl import runtime

# A compilation cache of this test run only (the suite's time is that of a cold start), shared by
# its workers and by the commands the tests start as subprocesses, which compile many of the same
# programs. The main process makes it before it starts the workers (pytest-xdist), which inherit it.
if "PYTEST_XDIST_WORKER" not in os.environ:
    os.environ["MJXRL_CACHE_DIR"] = tempfile.mkdtemp(prefix="mjxrl-test-cache-")
    atexit.register(shutil.rmtree, os.environ["MJXRL_CACHE_DIR"], True)
    # the commands' measured rates (`mjxrl.progress.Rates`) there too, never in the user's ~/.cache
    os.environ["MJXRL_RATES"] = os.path.join(os.environ["MJXRL_CACHE_DIR"], "rates.json")
runtime.configure()  # the commands' settings: XLA CPU flags, full float32 matmuls, that cache
from envs.panda.reach import PandaReach, ReachConfig  # noqa: E402


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: an end-to-end test of a minute or more (run first; CI runs it too)")


_COMPILE_EVENTS = {  # JAX's duration events: what a test's seconds went to, when MJXRL_TEST_PROFILE names a file
    "/jax/core/compile/jaxpr_trace_duration": "trace_s",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
    "/jax/core/compile/backend_compile_duration": "compile_s",
}
_spent: dict[str, float] = {}


def _listen(event: str, seconds: float, **_) -> None:
    if event in _COMPILE_EVENTS:
        _spent[_COMPILE_EVENTS[event]] = _spent.get(_COMPILE_EVENTS[event], 0.0) + seconds


if os.environ.get("MJXRL_TEST_PROFILE"):
    jax.monitoring.register_event_duration_secs_listener(_listen)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """With MJXRL_TEST_PROFILE=FILE: one JSON line a test (its seconds from setup to teardown, and the
    tracing, lowering and XLA compilation in this process among them; a command the test starts as a
    subprocess compiles uncounted) appended to FILE."""
    path = os.environ.get("MJXRL_TEST_PROFILE")
    if not path:
        yield
        return
    import json
    import time

    _spent.clear()
    tick = time.perf_counter()
    yield
    row = {"test": item.nodeid, "worker": os.environ.get("PYTEST_XDIST_WORKER", "main")}
    row["seconds"] = round(time.perf_counter() - tick, 2)
    row.update({k: round(_spent.get(k, 0.0), 2) for k in _COMPILE_EVENTS.values()})
    with open(path, "a") as f:
        f.write(json.dumps(row) + "\n")


def pytest_collection_modifyitems(items):
    """The slow end-to-end tests first: with two workers, they start at once rather than last."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture
def optimized():
    """XLA's full optimisation for the programs this test runs (it runs them long enough to pay, or
    compares two of them to the bit, as the commands compile them). JAX's in-memory caches are cleared
    first: a jitted function this process compiled earlier at the lowest level would be reused."""
    before = jax.config.read("jax_disable_most_optimizations")
    jax.config.update("jax_disable_most_optimizations", False)
    jax.clear_caches()
    yield
    jax.config.update("jax_disable_most_optimizations", before)


@pytest.fixture(scope="session")
def reach_env() -> PandaReach:
    return PandaReach(ReachConfig())


class TracedReach:
    """One Panda env whose settings are arguments: `reset(settings, key)` and `step(settings, state,
    action)` are jitted once for the whole process, and `settings(**overrides)` (a `ReachConfig`'s
    fields, validated as such) makes their first argument. Tests of other rewards, speeds, thresholds
    or horizons share the one compiled program instead of compiling an env each: the path a table's
    cells take (`Task.with_values`), equal to a constant config to float32 rounding
    (tests/test_sweeps.py)."""

    # the env's traceable fields that are numbers (a scene is a tree of arrays; the target range and the
    # clearance slot stay the env's own)
    FIELDS = tuple(f for f in PandaReach.traceable if f not in ("target_range", "scene", "clearance_obs"))

    def __init__(self, env: PandaReach):
        self.env = env
        self.reset = jax.jit(lambda values, key: env.with_values(values).reset(key))
        self.step = jax.jit(lambda values, state, action: env.with_values(values).step(state, action))

    def settings(self, **overrides) -> dict:
        """The traced values of the env's config with `overrides`, each of its default's dtype."""
        cfg, default, encode = dataclasses.replace(self.env.config, **overrides), self.env.config, self.env.encode
        return {
            f: jnp.asarray(encode(f, getattr(cfg, f)), jnp.asarray(encode(f, getattr(default, f))).dtype)
            for f in self.FIELDS
        }


@pytest.fixture(scope="session")
def traced_reach(reach_env) -> TracedReach:
    return TracedReach(reach_env)


@pytest.fixture(scope="session")
def reach_fns(reach_env):
    """jit(vmap(reset)) and jit(vmap(step)) of the default reach env, compiled once per session."""
    return jax.jit(jax.vmap(reach_env.reset)), jax.jit(jax.vmap(reach_env.step))


# The smallest runs that still cut training into two chunks (checkpoints, curves, resume checks).
TINY_OMNI = [
    "env=omni_primitive",
    "algo=ppo",
    "algo.num_envs=8",
    "algo.unroll_length=10",
    "algo.num_minibatches=2",
    "algo.total_steps=160",
    "algo.num_chunks=2",
    "eval_episodes=4",
]
TINY_PANDA = ["env=panda", "algo=sac", "preset=thesis", "algo.num_envs=4", "algo.learning_starts=32"]
TINY_PANDA += ["algo.batch_size=16"]
TINY_PANDA += ["algo.grad_updates_per_step=1", "algo.total_steps=64", "algo.num_chunks=2", "network=thesis"]
TINY_PANDA += ["eval_episodes=4"]


def _train(run_dir, overrides):
    from mjxrl import config, driver

    driver.train([config.load([*overrides, f"run_dir={run_dir}"])])
    return run_dir


@pytest.fixture(scope="session")
def tiny_omni_overrides() -> list[str]:
    return list(TINY_OMNI)


def _shared_run(tmp_path_factory, name, overrides):
    """A run trained once for the whole test run: the workers of pytest-xdist share one directory (the
    first to take the lock trains it, the others wait and read it), so it is not trained per worker."""
    if "PYTEST_XDIST_WORKER" not in os.environ:
        return _train(tmp_path_factory.mktemp(name), overrides)
    root = tmp_path_factory.getbasetemp().parent  # this test run's, above every worker's own
    run_dir, done = root / name, root / f"{name}.done"
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.is_file():
            shutil.rmtree(run_dir, ignore_errors=True)  # a worker that failed mid-way left it
            _train(run_dir, overrides)
            done.touch()
    return run_dir


@pytest.fixture(scope="session")
def tiny_omni_run(tmp_path_factory):
    """A PPO run on env=omni_primitive of 160 steps (two chunks), trained once per test run."""
    return _shared_run(tmp_path_factory, "omni_run", TINY_OMNI)


@pytest.fixture(scope="session")
def tiny_panda_run(tmp_path_factory):
    """A SAC run on env=panda of 64 steps (two chunks), trained once per test run."""
    return _shared_run(tmp_path_factory, "panda_run", TINY_PANDA)
