"""MJX environments with brax's Env API."""

import contextlib
import io

import mjxrl  # noqa: F401  (sets XLA flags before JAX starts)

# mujoco.mjx prints a notice to stdout when the optional warp backend is absent; we use the JAX
# backend, so the notice is noise on every command line. Import it once here, quietly.
with contextlib.redirect_stdout(io.StringIO()):
    import mujoco.mjx  # noqa: F401
