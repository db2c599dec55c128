"""The omni base's MuJoCo model with its payload and the traction limits that follow from it.

The MJCF (`omni.xml`) holds the base, the wheels' drive chain and the tyre model; here the payload
(a mass at an offset on the deck) is set, and each wheel's traction limit mu * N_i follows from the
static normal loads N_i of the three wheels under the centre of mass (the three equations of
vertical force and of moment about x and y). A payload thus changes the base's mass, its inertia,
how far its centre of mass sits from the drive centre, and how much grip each wheel has.
"""

import mujoco
import numpy as np

from robots import omni
from robots.omni import MODEL_PATH

BASE_MASS = 11.0  # kg (the MJCF's base)
GRAVITY = 9.81


_WHEELS = omni.WHEEL_BASE * np.stack([np.cos(omni.WHEEL_ANGLES), np.sin(omni.WHEEL_ANGLES)], 1)
# loads N = LOADS @ (m g, m g com_x, m g com_y): the inverse of vertical force and moments about x, y
LOADS = np.linalg.inv(np.vstack([np.ones(3), _WHEELS[:, 0], _WHEELS[:, 1]]))
# the payload, a 0.12 x 0.12 x 0.08 m box: its inertia per kg
PAYLOAD_BOX_INERTIA = np.array([0.12**2 + 0.08**2, 0.12**2 + 0.08**2, 2 * 0.12**2]) / 12.0


def wheel_loads(payload_mass, payload_xy, xp=np):
    """Static normal loads (N) of wheels 1..3 under the base (centred) plus the payload (`xp`: NumPy, or
    jax.numpy for a traced payload)."""
    mass = BASE_MASS + payload_mass
    com = xp.asarray(payload_xy) * payload_mass / mass
    return xp.asarray(LOADS) @ (mass * GRAVITY * xp.stack([xp.ones(()), com[0], com[1]]))


def build(
    sim_dt: float = 0.01,
    payload_mass: float = 0.0,
    payload_xy: tuple[float, float] = (0.0, 0.0),
    traction_mu: float = 0.6,
) -> mujoco.MjModel:
    """The compiled model. Raises ValueError when the centre of mass leaves the wheels' triangle."""
    loads = wheel_loads(payload_mass, payload_xy)
    if np.any(loads <= 0):
        raise ValueError(
            f"the payload at {tuple(payload_xy)} m lifts a wheel (normal loads {np.round(loads, 1).tolist()} N); "
            "move it nearer the centre"
        )
    spec = mujoco.MjSpec.from_file(str(MODEL_PATH))
    spec.option.timestep = sim_dt
    body = spec.body("payload")
    if payload_mass > 0:
        body.mass = payload_mass
        body.pos = [payload_xy[0], payload_xy[1], 0.1]
        body.inertia = payload_mass * PAYLOAD_BOX_INERTIA
    model = spec.compile()
    for i in range(3):
        act = model.actuator(f"traction{i + 1}").id
        model.actuator_forcerange[act] = [-traction_mu * loads[i], traction_mu * loads[i]]
    if payload_mass <= 0:
        model.geom_rgba[model.geom("payload").id, 3] = 0.0
    return model
