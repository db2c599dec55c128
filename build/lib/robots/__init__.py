"""The robots: model assets (MJCF), kinematics, the shared collision model and the path metrics.

The floor everything stands on: envs, agents and planners import it; it imports nothing else of the
project. Everything here works on raw arrays (joint vectors, poses) and is batched with `jax.vmap`.
"""

import contextlib
import io

# mujoco.mjx (imported by brax and by the envs) prints a notice to stdout when the optional warp
# backend is absent; we use the JAX backend, so the notice is noise on every command line and in
# every JSON a command prints. The packages above import this one first, so it is imported quietly.
with contextlib.redirect_stdout(io.StringIO()):
    import mujoco.mjx  # noqa: F401
