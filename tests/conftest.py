"""Shared, compiled-once pieces of the test suite."""

import jax
import pytest

from mjxrl import runtime

runtime.configure()  # the commands' settings: XLA CPU flags, full float32 matmuls
from envs.panda.reach import PandaReach, ReachConfig  # noqa: E402


@pytest.fixture(scope="session")
def reach_env() -> PandaReach:
    return PandaReach(ReachConfig())


@pytest.fixture(scope="session")
def reach_fns(reach_env):
    """jit(vmap(reset)) and jit(vmap(step)) of the default reach env, compiled once per session."""
    return jax.jit(jax.vmap(reach_env.reset)), jax.jit(jax.vmap(reach_env.step))


@pytest.fixture(scope="session")
def tiny_omni_run(tmp_path_factory):
    """A PPO run on env=omni_primitive of 160 steps (two chunks), trained once per session."""
    from mjxrl import config, runs, train

    run_dir = tmp_path_factory.mktemp("omni_run")
    cfg = config.load(
        [
            "env=omni_primitive",
            "algo=ppo",
            "algo.num_envs=8",
            "algo.unroll_length=10",
            "algo.num_minibatches=2",
            "algo.total_steps=160",
            "algo.num_chunks=2",
            "eval_episodes=4",
            f"hydra.run.dir={run_dir}",
        ]
    )
    env, learner = runs.build(cfg)
    train.run(cfg, env, learner)
    return run_dir
