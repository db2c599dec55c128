"""Shared, compiled-once pieces of the test suite."""

import jax
import pytest

import envs  # noqa: F401  (XLA flags, quiet mjx import)
from envs.panda.reach import PandaReach, ReachConfig


@pytest.fixture(scope="session")
def reach_env() -> PandaReach:
    return PandaReach(ReachConfig())


@pytest.fixture(scope="session")
def reach_fns(reach_env):
    """jit(vmap(reset)) and jit(vmap(step)) of the default reach env, compiled once per session."""
    return jax.jit(jax.vmap(reach_env.reset)), jax.jit(jax.vmap(reach_env.step))
