"""Pure-JAX agents: PPO, SAC, TD3, DDPG on brax-API envs (`agents.learner` is their contract)."""

import robots  # noqa: F401  (first: mujoco.mjx, which brax imports, imported quietly)
