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
