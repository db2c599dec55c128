"""mjxrl: massively parallel robot learning and planning on MuJoCo MJX and JAX."""

import importlib.util
import os

# XLA's CPU fusion emitters compile MJX's kinematics into kernels that run three orders of
# magnitude slower than the classic emitters (1.7 s against 1 ms for 64 Panda arms with jax 0.10).
# Where no GPU plugin is installed, JAX runs on the CPU: use the classic emitters there.
_CPU_FLAG = "--xla_cpu_use_fusion_emitters=false"
if not any(importlib.util.find_spec(p) for p in ("jax_cuda12_plugin", "jax_cuda13_plugin", "jax_rocm7_plugin")):
    if _CPU_FLAG.split("=")[0] not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + _CPU_FLAG).strip()

import jax  # noqa: E402  (after the flags above)

# Several hosts: every process calls jax.distributed.initialize() before any computation (module
# constants below are device arrays), with the coordinator from JAX_COORDINATOR_ADDRESS,
# JAX_NUM_PROCESSES and JAX_PROCESS_ID (or a cluster's own variables, which jax detects).
if os.environ.get("MJXRL_DISTRIBUTED") == "1":
    jax.distributed.initialize()

# Full float32 matrix products everywhere: TF32 on recent NVIDIA GPUs perturbs MJX's dynamics and
# has broken MJX training; our networks are small enough that the cost is negligible.
jax.config.update("jax_default_matmul_precision", "highest")


def load_policy(run_dir, seed_index: int = 0):
    """A trained run's deterministic policy, `policy(obs [B, obs_dim]) -> action [B, act_dim]` on NumPy arrays.

    From the run directory's newest checkpoint (see `mjxrl.export` for ONNX and NumPy-only exports).
    """
    from mjxrl.export import load_policy as _load

    return _load(run_dir, seed_index)
