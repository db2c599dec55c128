"""The sharded path: a run split over 4 (host) devices computes what one device computes."""

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = textwrap.dedent(
    """
    import os
    os.environ["XLA_FLAGS"] = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4"
    import jax, jax.numpy as jnp, numpy as np
    from mjxrl import config, distributed, program, runs, runtime
    runtime.configure()  # the commands' settings, and the test run's compilation cache
    from planners.sampling import PlannerConfig, env_problems, solve
    assert jax.device_count() == 4, jax.devices()

    def chunk(overrides, n):
        p = program.Program([config.load(overrides + [f"devices={n}"])])
        state = p.place(p.init())
        p.compile(state, 2)
        state, _ = p.train(state, 2)
        return state

    for overrides in (
        ["env=omni_primitive", "algo=ppo", "algo.num_envs=8", "algo.unroll_length=4", "algo.num_minibatches=2"],
        ["env=omni_primitive", "algo=sac", "algo.num_envs=8", "algo.learning_starts=16", "algo.batch_size=16",
         "algo.buffer_size=64", "algo.grad_updates_per_step=2"],
    ):
        one, four = chunk(overrides, 1), chunk(overrides, 4)
        params = lambda s: s.params if hasattr(s, "params") else s.learning
        sharded = [l for l in jax.tree.leaves(four) if len(getattr(l, "sharding", None).device_set) == 4 and
                   not l.sharding.is_fully_replicated]
        assert sharded, "nothing was split over the devices"
        for a, b in zip(jax.tree.leaves(params(one)), jax.tree.leaves(params(four))):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-5)
        print(overrides[1], "ok", len(sharded), "sharded leaves")

    # batched planning split over the devices: the same answers
    cfg = config.load(["env=panda"])
    env, _ = runs.build(cfg)
    pc = PlannerConfig(nodes=128, max_iters=256, shortcut_tries=8, ik_seeds=16, ik_iters=16, goals=2)
    keys = jax.random.split(jax.random.PRNGKey(0), 8)
    problems = env_problems(env, keys, jax.random.split(jax.random.PRNGKey(1), 8), pc)
    plan_keys = jax.random.split(jax.random.PRNGKey(2), 8)
    a = solve("rrtc", problems, plan_keys, pc)
    b = solve("rrtc", distributed.shard_batch(problems, 4), distributed.shard_batch(plan_keys, 4), pc)
    assert np.array_equal(np.asarray(a.success), np.asarray(b.success))
    np.testing.assert_allclose(np.asarray(a.jd), np.asarray(b.jd), rtol=1e-5)
    print("planning ok")
    """
)


@pytest.mark.slow
def test_sharded_runs_match_one_device():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, cwd=ROOT, timeout=1200)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.count(" ok ") == 2 and "planning ok" in out.stdout


@pytest.mark.parametrize(
    "variables, message",
    [
        ({}, "MJXRL_DISTRIBUTED=1 needs the coordinator: set JAX_COORDINATOR_ADDRESS=HOST:PORT"),
        ({"JAX_COORDINATOR_ADDRESS": "localhost"}, "JAX_COORDINATOR_ADDRESS must be HOST:PORT, got 'localhost'"),
        ({"JAX_COORDINATOR_ADDRESS": "127.0.0.1:1"}, "needs JAX_NUM_PROCESSES and JAX_PROCESS_ID as whole numbers"),
        (
            {"JAX_COORDINATOR_ADDRESS": "127.0.0.1:1", "JAX_NUM_PROCESSES": "2", "JAX_PROCESS_ID": "2"},
            "JAX_PROCESS_ID must be in [0, 2) for JAX_NUM_PROCESSES=2, got 2",
        ),
        (  # nothing listens on port 1: process 1 gives up after the timeout instead of JAX aborting it
            {"JAX_COORDINATOR_ADDRESS": "127.0.0.1:1", "JAX_NUM_PROCESSES": "2", "JAX_PROCESS_ID": "1"},
            "the coordinator at 127.0.0.1:1 did not answer within 1 s",
        ),
    ],
)
def test_the_distributed_runtime_refuses_bad_settings_in_one_line(monkeypatch, variables, message):
    import jax

    from mjxrl import cli, runtime

    for k in ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID", *runtime.CLUSTERS):
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("MJXRL_DISTRIBUTED_TIMEOUT", "1")
    for k, v in variables.items():
        monkeypatch.setenv(k, v)
    with pytest.raises(cli.UsageError) as e:
        runtime._initialize_distributed(jax)
    assert message in str(e.value) and "\n" not in str(e.value)


DECLARED = textwrap.dedent(
    """
    import os
    os.environ["XLA_FLAGS"] = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2"
    import jax, numpy as np
    from mjxrl import config, program, runtime
    runtime.configure()
    # 256 envs beside the default network's 256-wide layers: a split guessed from lengths took the
    # layers' kernels and biases for batch axes
    words = ["env=panda", "algo=sac", "algo.num_envs=256", "algo.learning_starts=256", "algo.batch_size=32",
             "algo.buffer_size=1024", "algo.grad_updates_per_step=1", "network=default"]

    def chunk(n):
        p = program.Program([config.load(words + [f"devices={n}"])])
        state = p.place(p.init())
        p.compile(state, 3)
        return p.train(state, 3)

    (one, m1), (two, m2) = chunk(1), chunk(2)
    split = lambda x: not x.sharding.is_fully_replicated
    assert not any(split(x) for x in jax.tree.leaves(two.learning)), "a parameter or optimiser leaf was split"
    assert not any(split(x) for x in jax.tree.leaves(two.obs_stats))
    assert all(split(x) for x in jax.tree.leaves(two.env_state) if x.ndim >= 1), "an env leaf was not split"
    assert all(split(x) for x in jax.tree.leaves(two.buffer.data)), "a replay row leaf was not split"
    for k in m1:
        if k != "episode":
            np.testing.assert_allclose(np.asarray(m2[k]), np.asarray(m1[k]), rtol=1e-3, atol=1e-3, err_msg=k)
    print("declared ok")
    """
)


def test_batch_axes_are_declared_so_a_layer_as_wide_as_the_envs_stays_whole():
    out = subprocess.run([sys.executable, "-c", DECLARED], capture_output=True, text=True, cwd=ROOT, timeout=1200)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "declared ok" in out.stdout


def test_the_one_private_jax_api_is_where_the_heartbeat_looks_for_it():
    """`runtime.kv_client` reads `jax._src.distributed.global_state.client` (JAX has no public key-value
    store): the attribute is there in this JAX; before `jax.distributed.initialize` it is None, which is
    one line naming the version (a distributed run's processes use the client: test_multiprocess.py)."""
    from jax._src import distributed

    from mjxrl import cli, runtime

    assert hasattr(distributed.global_state, "client")
    with pytest.raises(cli.UsageError, match=r"jax \S+: no key-value store client"):
        runtime.kv_client()
