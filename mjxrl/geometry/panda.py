"""Franka Emika Panda kinematics in JAX, from Franka's published modified-DH parameters.

The same numbers build `envs/panda/panda.xml`; `tests/test_panda_model.py` checks MJX's forward
kinematics of that model against an independent NumPy DH chain. Everything here is written for one
joint vector `q: [7]` (rad) and batched with `jax.vmap`.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

# Modified DH (a [m], d [m], alpha [rad]) of joints 1..7 and the flange (Craig's convention:
# T_i = RotX(alpha) TransX(a) RotZ(q_i) TransZ(d)).
DH_A = np.array([0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088, 0.0])
DH_D = np.array([0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0, 0.107])
DH_ALPHA = np.array([0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2, 0.0])

Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
VEL_LIMIT = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])  # rad/s
TORQUE_LIMIT = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])  # N m
HOME = np.array([0.0, 0.0, 0.0, -1.5708, 0.0, 1.5708, -0.7853])  # Menagerie keyframe "home"

HAND_YAW = -np.pi / 4  # the hand sits on the flange rotated -45 deg about z
FINGERTIP_OFFSET = 0.1034  # m, fingertip centre beyond the flange along the hand's z axis


class Pose(NamedTuple):
    """A rigid pose: position `pos: [3]` (m) and unit quaternion `quat: [4]` (w, x, y, z)."""

    pos: jax.Array
    quat: jax.Array


def _dh_transform(a: float, d: float, alpha: float, theta: jax.Array) -> jax.Array:
    """Homogeneous transform [4, 4] of one modified-DH link."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    ct, st = jnp.cos(theta), jnp.sin(theta)
    zero, one = jnp.zeros_like(theta), jnp.ones_like(theta)
    return jnp.stack(
        [
            jnp.stack([ct, -st, zero, a * one]),
            jnp.stack([st * ca, ct * ca, -sa * one, -sa * d * one]),
            jnp.stack([st * sa, ct * sa, ca * one, ca * d * one]),
            jnp.stack([zero, zero, zero, one]),
        ]
    )


def link_transforms(q: jax.Array) -> jax.Array:
    """World transforms [8, 4, 4] of the frames of links 1..7 and the flange for joints `q: [7]`."""
    thetas = jnp.concatenate([q, jnp.zeros((1,), q.dtype)])
    frames = []
    t = jnp.eye(4, dtype=q.dtype)
    for i in range(8):
        t = t @ _dh_transform(DH_A[i], DH_D[i], DH_ALPHA[i], thetas[i])
        frames.append(t)
    return jnp.stack(frames)


def _hand_offset() -> np.ndarray:
    """Transform [4, 4] from the flange to the fingertip centre."""
    c, s = np.cos(HAND_YAW), np.sin(HAND_YAW)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    t[2, 3] = FINGERTIP_OFFSET
    return t


_FLANGE_TO_GRIPPER = _hand_offset()


def rotation_to_quat(r: jax.Array) -> jax.Array:
    """Unit quaternion [4] (w, x, y, z, w >= 0) of a rotation matrix `r: [3, 3]`.

    Uses the branch-free form of Shepperd's method: all four candidates are built and the best
    conditioned one is selected, so the function is safe under `vmap` and `jit`.
    """
    tr = jnp.trace(r)
    candidates = jnp.stack(
        [
            jnp.stack([1 + tr, r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]),
            jnp.stack([r[2, 1] - r[1, 2], 1 + 2 * r[0, 0] - tr, r[0, 1] + r[1, 0], r[0, 2] + r[2, 0]]),
            jnp.stack([r[0, 2] - r[2, 0], r[0, 1] + r[1, 0], 1 + 2 * r[1, 1] - tr, r[1, 2] + r[2, 1]]),
            jnp.stack([r[1, 0] - r[0, 1], r[0, 2] + r[2, 0], r[1, 2] + r[2, 1], 1 + 2 * r[2, 2] - tr]),
        ]
    )
    best = jnp.argmax(jnp.stack([tr, r[0, 0], r[1, 1], r[2, 2]]))
    quat = candidates[best]
    quat = quat / jnp.linalg.norm(quat)
    return quat * jnp.where(quat[0] < 0, -1.0, 1.0)


def gripper_pose(q: jax.Array) -> Pose:
    """Pose of the fingertip centre (the gripper point g of the thesis) for joints `q: [7]`."""
    t = link_transforms(q)[-1] @ _FLANGE_TO_GRIPPER
    return Pose(pos=t[:3, 3], quat=rotation_to_quat(t[:3, :3]))
