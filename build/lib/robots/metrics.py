"""Path metrics of the Panda thesis (panda-arm-rl-vs-planners-thesis, section 2.1).

For a path p of joint vectors theta_1..theta_m with gripper positions g_i and gripper quaternions q_i:
  JD(p) = sum_i ||theta_i - theta_{i+1}||      (rad)
  CD(p) = sum_i ||g_i - g_{i+1}||              (m)
  OC(p) = sum_i arccos(q_i^T q_{i+1})          (rad)
Here are the per-step increments, which an environment accumulates as it moves (the planners sum a
found path's steps in `planners.sampling.core`).
Quaternions are compared up to sign (q and -q are the same orientation), so the increment is
arccos(|q_i^T q_{i+1}|).
"""

import jax
import jax.numpy as jnp


def joint_step(theta_t: jax.Array, theta_tp1: jax.Array) -> jax.Array:
    """||theta_t - theta_tp1|| over the last axis: [..., n] -> [...]."""
    return jnp.linalg.norm(theta_tp1 - theta_t, axis=-1)


def cartesian_step(g_t: jax.Array, g_tp1: jax.Array) -> jax.Array:
    """||g_t - g_tp1||: [..., 3] -> [...] (m)."""
    return jnp.linalg.norm(g_tp1 - g_t, axis=-1)


def orientation_step(quat_t: jax.Array, quat_tp1: jax.Array) -> jax.Array:
    """arccos(|quat_t . quat_tp1|): [..., 4] -> [...] (rad), for unit quaternions.

    Evaluated as 2 atan2(|q_t - s q_tp1|, |q_t + s q_tp1|) with s = sign(q_t . q_tp1), which is the
    same angle (tan(x / 2) = sqrt((1 - cos x) / (1 + cos x))) but keeps float32 precision for the
    small rotations of one control step, where arccos of a dot product near 1 loses it.
    """
    sign = jnp.where(jnp.sum(quat_t * quat_tp1, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    diff = jnp.linalg.norm(quat_t - sign * quat_tp1, axis=-1)
    total = jnp.linalg.norm(quat_t + sign * quat_tp1, axis=-1)
    return 2.0 * jnp.arctan2(diff, total)
