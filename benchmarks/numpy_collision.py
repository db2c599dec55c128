"""The shared collision model in plain NumPy: the peer of `robots.collision` in the benchmarks.

Same spheres, capsules, self pairs and frames (`model_constants()` copies them out of the JAX model);
the forward kinematics is the textbook product of 4 x 4 DH matrices. Used as the CPU peer of the
collision benchmark and as OMPL's state validity checker in the planner benchmark.
"""

import numpy as np

from robots import collision, panda


def numpy_frames(q: np.ndarray, model: dict) -> np.ndarray:
    """[N, 9, 4, 4] robot frames by 4 x 4 products of the DH links (the textbook form)."""
    n = q.shape[0]
    frames = np.zeros((n, 9, 4, 4))
    t = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    frames[:, 0] = t
    for i in range(8):
        theta = q[:, i] if i < 7 else np.zeros(n)
        ca, sa = np.cos(model["dh_alpha"][i]), np.sin(model["dh_alpha"][i])
        ct, st = np.cos(theta), np.sin(theta)
        link = np.zeros((n, 4, 4))
        link[:, 0, 0], link[:, 0, 1], link[:, 0, 3] = ct, -st, model["dh_a"][i]
        link[:, 1, 0], link[:, 1, 1], link[:, 1, 2], link[:, 1, 3] = ca * st, ca * ct, -sa, -sa * model["dh_d"][i]
        link[:, 2, 0], link[:, 2, 1], link[:, 2, 2], link[:, 2, 3] = sa * st, sa * ct, ca, ca * model["dh_d"][i]
        link[:, 3, 3] = 1
        t = t @ link
        if i < 7:
            frames[:, i + 1] = t
    yaw = np.eye(4)
    c, s = np.cos(model["hand_yaw"]), np.sin(model["hand_yaw"])
    yaw[:2, :2] = [[c, -s], [s, c]]
    frames[:, 8] = t @ yaw
    return frames


def numpy_segment_distance(p0, p1, q0, q1):
    """Ericson's closest points of two segments, vectorised over leading axes."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = (d1 * d1).sum(-1), (d2 * d2).sum(-1), (d2 * r).sum(-1)
    c, b = (d1 * r).sum(-1), (d1 * d2).sum(-1)
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12 * np.maximum(a * e, 1e-12), np.clip((b * f - c * e) / denom, 0, 1), 0.0)
        t = np.where(e > 1e-12, (b * s + f) / e, 0.0)
        tc = np.clip(t, 0, 1)
        s = np.where(t == tc, s, np.where(a > 1e-12, np.clip((b * tc - c) / a, 0, 1), 0.0))
    return np.linalg.norm(p0 + s[..., None] * d1 - (q0 + tc[..., None] * d2), axis=-1)


def model_constants() -> dict:
    """The robot's collision model as plain NumPy arrays (picklable; workers need no JAX)."""
    m = collision.robot_spheres()
    keys = ("frame", "local", "radius", "capsule_frame", "capsule_ends", "capsule_radius", "self_pairs")
    consts = {k: np.asarray(getattr(m, k)) for k in keys}
    consts.update(
        dh_a=panda.DH_A,
        dh_d=panda.DH_D,
        dh_alpha=panda.DH_ALPHA,
        hand_yaw=panda.HAND_YAW,
        floor_from=collision.FLOOR_FRAMES_FROM,
    )
    return consts


def numpy_in_collision(
    q: np.ndarray, boxes: np.ndarray, floor: float, model: dict | None = None, margin: float = 0.0
) -> np.ndarray:
    """[N] bool: configurations `q: [N, 7]` within `margin` of a box, the floor or themselves."""
    model = model_constants() if model is None else model
    frames = numpy_frames(q, model)
    sphere_frames = frames[:, model["frame"]]
    rot, pos = sphere_frames[..., :3, :3], sphere_frames[..., :3, 3]
    centres = np.einsum("nsij,sj->nsi", rot, model["local"]) + pos
    d = np.abs(centres[:, :, None] - boxes[None, None, :, :3]) - boxes[None, None, :, 3:]
    sdf = np.linalg.norm(np.maximum(d, 0), axis=-1) + np.minimum(d.max(-1), 0)
    dist = sdf.min(-1)
    dist = np.where(model["frame"] >= model["floor_from"], np.minimum(dist, centres[..., 2] - floor), dist)
    obstacle_hit = np.any(dist - model["radius"] < margin, axis=1)
    cf = frames[:, np.repeat(model["capsule_frame"], 2)]
    ends = (np.einsum("nkij,kj->nki", cf[..., :3, :3], model["capsule_ends"].reshape(-1, 3)) + cf[..., :3, 3]).reshape(
        q.shape[0], -1, 2, 3
    )
    i, j = model["self_pairs"].T
    gap = numpy_segment_distance(ends[:, i, 0], ends[:, i, 1], ends[:, j, 0], ends[:, j, 1])
    self_hit = np.any(gap - model["capsule_radius"][i] - model["capsule_radius"][j] < margin, axis=1)
    return obstacle_hit | self_hit
