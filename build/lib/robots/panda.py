"""Franka Emika Panda kinematics in JAX, from Franka's published modified-DH parameters.

The same numbers build `robots/panda.xml`; `tests/test_panda_model.py` checks MJX's forward
kinematics of that model against an independent NumPy DH chain. Everything here is written for one
joint vector `q: [7]` (rad) and batched with `jax.vmap`.
"""

from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

MODEL_PATH = Path(__file__).with_name("panda.xml")  # the MJCF: links, capsules, velocity servos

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


# The chain is written entry by entry on scalars (arrays of the batch shape) rather than as 4 x 4
# matrix products: the DH constants are 0 or +-1 in most places, the products with them vanish at
# trace time, and what remains is one fused elementwise kernel instead of eight tiny batched matrix
# multiplications (about ten times faster under vmap on CPU and GPU alike).


def _mul(a, b):
    if isinstance(a, float | int) and isinstance(b, float | int):
        return a * b
    for x, y in ((a, b), (b, a)):
        if isinstance(x, float | int):
            return 0.0 if x == 0 else y if x == 1 else -y if x == -1 else x * y
    return a * b


def _sum(*terms):
    terms = [t for t in terms if not (isinstance(t, float | int) and t == 0)]
    if not terms:
        return 0.0
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def _clean(x: float) -> float:
    """cos/sin of the DH angles, with the float noise of cos(pi / 2) rounded to an exact 0."""
    return float(np.round(x)) if abs(x - np.round(x)) < 1e-12 else float(x)


def _dh_link(a: float, d: float, alpha: float, ct, st):
    """Rotation (3 x 3 nested lists) and translation (3) of one modified-DH link."""
    ca, sa = _clean(np.cos(alpha)), _clean(np.sin(alpha))
    rot = [[ct, _mul(-1, st), 0.0], [_mul(ca, st), _mul(ca, ct), -sa], [_mul(sa, st), _mul(sa, ct), ca]]
    return rot, [a, -sa * d, ca * d]


def _compose(rot, pos, link_rot, link_pos):
    new_rot = [[_sum(*(_mul(rot[i][k], link_rot[k][j]) for k in range(3))) for j in range(3)] for i in range(3)]
    new_pos = [_sum(pos[i], *(_mul(rot[i][k], link_pos[k]) for k in range(3))) for i in range(3)]
    return new_rot, new_pos


def _chain(q: jax.Array):
    """(rotation, translation) of links 1..7 and the flange, as nested lists of scalar arrays."""
    rot = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    pos = [0.0, 0.0, 0.0]
    cos, sin = jnp.cos(q), jnp.sin(q)
    frames = []
    for i in range(8):
        ct, st = (cos[i], sin[i]) if i < 7 else (1.0, 0.0)
        rot, pos = _compose(rot, pos, *_dh_link(DH_A[i], DH_D[i], DH_ALPHA[i], ct, st))
        frames.append((rot, pos))
    return frames


def _as_array(rot, pos, like: jax.Array) -> jax.Array:
    """A [4, 4] homogeneous transform from nested lists of scalars."""
    full = lambda x: jnp.broadcast_to(jnp.asarray(x, like.dtype), like.shape)  # noqa: E731
    rows = [[full(rot[i][j]) for j in range(3)] + [full(pos[i])] for i in range(3)]
    rows.append([full(0.0), full(0.0), full(0.0), full(1.0)])
    return jnp.stack([jnp.stack(r) for r in rows])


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
    quat = jnp.sum(jnp.where((jnp.arange(4) == best)[:, None], candidates, 0.0), axis=0)
    quat = quat / jnp.linalg.norm(quat)
    return quat * jnp.where(quat[0] < 0, -1.0, 1.0)


@jax.jit  # traced once per shape in a process, whatever programs contain it
def gripper_pose(q: jax.Array) -> Pose:
    """Pose of the fingertip centre (the gripper point g of the thesis) for joints `q: [7]`."""
    rot, pos = _chain(q)[-1]
    offset = _FLANGE_TO_GRIPPER
    rot, pos = _compose(rot, pos, offset[:3, :3].tolist(), offset[:3, 3].tolist())
    r = _as_array(rot, pos, q[0])
    return Pose(pos=r[:3, 3], quat=rotation_to_quat(r[:3, :3]))
