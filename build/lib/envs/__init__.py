"""MJX environments with brax's Env API, and the protocol mjxrl's generic code relies on (`envs.base`)."""

import robots  # noqa: F401  (first: mujoco.mjx imported quietly)
