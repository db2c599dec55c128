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


def wheel_loads(payload_mass: float, payload_xy: tuple[float, float]) -> np.ndarray:
    """Static normal loads (N) of wheels 1..3 under the base (centred) plus the payload."""
    mass = BASE_MASS + payload_mass
    com = np.asarray(payload_xy, float) * payload_mass / mass
    wheels = omni.WHEEL_BASE * np.stack([np.cos(omni.WHEEL_ANGLES), np.sin(omni.WHEEL_ANGLES)], 1)
    a = np.vstack([np.ones(3), wheels[:, 0], wheels[:, 1]])
    return np.linalg.solve(a, mass * GRAVITY * np.array([1.0, com[0], com[1]]))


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
        # a 0.12 x 0.12 x 0.08 m box of that mass
        body.inertia = payload_mass / 12.0 * np.array([0.12**2 + 0.08**2, 0.12**2 + 0.08**2, 2 * 0.12**2])
    model = spec.compile()
    for i in range(3):
        act = model.actuator(f"traction{i + 1}").id
        model.actuator_forcerange[act] = [-traction_mu * loads[i], traction_mu * loads[i]]
    if payload_mass <= 0:
        model.geom_rgba[model.geom("payload").id, 3] = 0.0
    return model
