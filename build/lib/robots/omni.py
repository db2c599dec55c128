"""Three-wheel omni-drive kinematics (Festo Robotino 2 drive model) in JAX.

Wheels 1, 2, 3 sit at 60, 180 and 300 degrees from the forward x axis, `WHEEL_BASE` from the centre;
wheel i drives along d_i = (-sin a_i, cos a_i). With (vx, vy) the base's velocity in its own frame
and w its yaw rate, the rim speeds are r_w * omega_i = d_i . (vx, vy) + r_b * w, which is the drive
model's inverse kinematics in motor rpm (k = 60 gear / (2 pi r_w)):
    m1 = (-(sqrt3/2) vx + vy/2 + r_b w) k,  m2 = (-vy + r_b w) k,  m3 = ((sqrt3/2) vx + vy/2 + r_b w) k.
The forward kinematics is its exact inverse:
    vx = r_w (omega_3 - omega_1) / sqrt3,  vy = r_w (omega_1 + omega_3 - 2 omega_2) / 3,
    w  = r_w (omega_1 + omega_2 + omega_3) / (3 r_b).
"""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

MODEL_PATH = Path(__file__).with_name("omni.xml")  # the MJCF: base, three driven wheels, payload

WHEEL_RADIUS = 0.040  # m
WHEEL_BASE = 0.132  # m, base centre to wheel centre
GEAR = 16.0
WHEEL_ANGLES = np.deg2rad([60.0, 180.0, 300.0])
DRIVE = np.stack([-np.sin(WHEEL_ANGLES), np.cos(WHEEL_ANGLES)], axis=1)  # [3, 2] drive directions
RPM_PER_MPS = 60.0 * GEAR / (2.0 * np.pi * WHEEL_RADIUS)  # k: motor rpm per m/s of rim speed
# The paper's action bound: +-827 motor rpm, i.e. 5.41 rad/s at the wheel (0.216 m/s rim speed).
MAX_MOTOR_RPM = 827.0
MAX_WHEEL_SPEED = MAX_MOTOR_RPM * 2.0 * np.pi / 60.0 / GEAR  # rad/s
BASE_RADIUS = 0.185  # m: the chassis, a disc (robots/omni.xml); the footprint navigation checks


# The eight movement primitives of the hierarchical navigation paper: name -> (dx, dy) in the
# start frame (m); x forward, y left. This order is the primitive one-hot of the env and the action
# index of grid value iteration.
PRIMITIVES = {
    "forward_1m": (1.0, 0.0),
    "backward_1m": (-1.0, 0.0),
    "right_1m": (0.0, -1.0),
    "left_1m": (0.0, 1.0),
    "forward_25cm": (0.25, 0.0),
    "backward_25cm": (-0.25, 0.0),
    "right_25cm": (0.0, -0.25),
    "left_25cm": (0.0, 0.25),
}
PRIMITIVE_INDEX = {name: i for i, name in enumerate(PRIMITIVES)}


def wheel_speeds(velocity: jax.Array) -> jax.Array:
    """Inverse kinematics: body velocity (vx, vy, w) [..., 3] -> wheel speeds [..., 3] (rad/s)."""
    v = jnp.asarray(velocity)
    s = np.sqrt(3.0) / 2.0
    vx, vy, w = v[..., 0], v[..., 1], v[..., 2]
    rim = jnp.stack([-s * vx + 0.5 * vy + WHEEL_BASE * w, -vy + WHEEL_BASE * w, s * vx + 0.5 * vy + WHEEL_BASE * w], -1)
    return rim / WHEEL_RADIUS


def motor_rpm(velocity: jax.Array) -> jax.Array:
    """The drive model's motor speeds (rpm) for body velocity (vx, vy, w) [..., 3]."""
    return wheel_speeds(velocity) * WHEEL_RADIUS * RPM_PER_MPS


def body_velocity(omega: jax.Array) -> jax.Array:
    """Forward kinematics: wheel speeds [..., 3] (rad/s) -> body velocity (vx, vy, w) [..., 3]."""
    o = jnp.asarray(omega)
    o1, o2, o3 = o[..., 0], o[..., 1], o[..., 2]
    vx = WHEEL_RADIUS * (o3 - o1) / np.sqrt(3.0)
    vy = WHEEL_RADIUS * (o1 + o3 - 2.0 * o2) / 3.0
    w = WHEEL_RADIUS * (o1 + o2 + o3) / (3.0 * WHEEL_BASE)
    return jnp.stack([vx, vy, w], -1)


def integrate(pose: jax.Array, velocity: jax.Array, duration: float) -> jax.Array:
    """Pose (x, y, yaw) after holding body velocity (vx, vy, w) for `duration` s (exact arcs)."""
    x, y, yaw = pose[..., 0], pose[..., 1], pose[..., 2]
    vx, vy, w = velocity[..., 0], velocity[..., 1], velocity[..., 2]
    dyaw = w * duration
    small = jnp.abs(dyaw) < 1e-6
    safe = jnp.where(small, 1.0, dyaw)
    # the body-frame displacement of a constant twist: (sin d, 1 - cos d) / d rotation of v t
    a = jnp.where(small, 1.0 - dyaw**2 / 6.0, jnp.sin(safe) / safe)
    b = jnp.where(small, dyaw / 2.0, (1.0 - jnp.cos(safe)) / safe)
    dx_body = (a * vx - b * vy) * duration
    dy_body = (b * vx + a * vy) * duration
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    return jnp.stack([x + c * dx_body - s * dy_body, y + s * dx_body + c * dy_body, yaw + dyaw], -1)
