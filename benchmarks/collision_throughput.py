"""Configurations collision-checked per second: the Panda against k boxes, with self collision.

    python benchmarks/collision_throughput.py [--boxes 1 4 16 64] [--batch 1048576] [--out DIR] [--name NAME]

One check = forward kinematics, the sphere cover against k axis-aligned boxes and the floor, and
the capsule self-collision pairs (`mjxrl.geometry.collision.in_collision`). The peer in the same run
is a vectorised NumPy implementation of the same model (same spheres, same pairs, checked equal on
the first configurations), on this machine's CPU. Writes `collision_throughput.json` (or `--name`),
one file per device: run it on the CPU and on the GPU.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import time  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from common import header, time_compiled, write  # noqa: E402

import envs  # noqa: E402, F401
from mjxrl.geometry import collision, panda  # noqa: E402


def numpy_frames(q: np.ndarray) -> np.ndarray:
    """[N, 9, 4, 4] robot frames by 4 x 4 products of the DH links (the textbook form)."""
    n = q.shape[0]
    frames = np.zeros((n, 9, 4, 4))
    t = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    frames[:, 0] = t
    for i in range(8):
        theta = q[:, i] if i < 7 else np.zeros(n)
        ca, sa = np.cos(panda.DH_ALPHA[i]), np.sin(panda.DH_ALPHA[i])
        ct, st = np.cos(theta), np.sin(theta)
        link = np.zeros((n, 4, 4))
        link[:, 0, 0], link[:, 0, 1], link[:, 0, 3] = ct, -st, panda.DH_A[i]
        link[:, 1, 0], link[:, 1, 1], link[:, 1, 2], link[:, 1, 3] = ca * st, ca * ct, -sa, -sa * panda.DH_D[i]
        link[:, 2, 0], link[:, 2, 1], link[:, 2, 2], link[:, 2, 3] = sa * st, sa * ct, ca, ca * panda.DH_D[i]
        link[:, 3, 3] = 1
        t = t @ link
        if i < 7:
            frames[:, i + 1] = t
    yaw = np.eye(4)
    c, s = np.cos(panda.HAND_YAW), np.sin(panda.HAND_YAW)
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


def numpy_in_collision(q: np.ndarray, boxes: np.ndarray, floor: float) -> np.ndarray:
    model = collision.robot_spheres()
    frames = numpy_frames(q)
    sphere_frames = frames[:, model.frame]
    rot, pos = sphere_frames[..., :3, :3], sphere_frames[..., :3, 3]
    centres = np.einsum("nsij,sj->nsi", rot, model.local) + pos
    d = np.abs(centres[:, :, None] - boxes[None, None, :, :3]) - boxes[None, None, :, 3:]
    sdf = np.linalg.norm(np.maximum(d, 0), axis=-1) + np.minimum(d.max(-1), 0)
    dist = sdf.min(-1)
    dist = np.where(model.frame >= collision.FLOOR_FRAMES_FROM, np.minimum(dist, centres[..., 2] - floor), dist)
    obstacle_hit = np.any(dist - model.radius < 0, axis=1)
    cf = frames[:, np.repeat(model.capsule_frame, 2)]
    ends = (np.einsum("nkij,kj->nki", cf[..., :3, :3], model.capsule_ends.reshape(-1, 3)) + cf[..., :3, 3]).reshape(
        q.shape[0], -1, 2, 3
    )
    i, j = model.self_pairs.T
    gap = numpy_segment_distance(ends[:, i, 0], ends[:, i, 1], ends[:, j, 0], ends[:, j, 1])
    self_hit = np.any(gap - model.capsule_radius[i] - model.capsule_radius[j] < 0, axis=1)
    return obstacle_hit | self_hit


def random_boxes(k: int, rng) -> np.ndarray:
    centre = rng.uniform([0.2, -0.6, 0.0], [0.8, 0.6, 0.8], (k, 3))
    half = rng.uniform(0.02, 0.1, (k, 3))
    return np.concatenate([centre, half], axis=1).astype(np.float32)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--boxes", type=int, nargs="+", default=[1, 4, 16, 64])
    parser.add_argument("--batch", type=int, default=None, help="configurations per call (1 M on GPU, 64 k on CPU)")
    parser.add_argument("--numpy-batch", type=int, default=4096)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--name", default=None)
    args = parser.parse_args()
    gpu = jax.devices()[0].platform == "gpu"
    batch = args.batch or (1 << 20 if gpu else 1 << 16)
    name = args.name or ("collision_throughput" if gpu else "collision_throughput_cpu")
    record = header(name)
    rng = np.random.default_rng(0)
    q = rng.uniform(panda.Q_MIN, panda.Q_MAX, (batch, 7)).astype(np.float32)
    rows = []
    for k in args.boxes:
        boxes = random_boxes(k, rng)
        obstacles = collision.Obstacles.make(boxes=boxes, floor=0.0)
        check = jax.vmap(lambda q, ob=obstacles: collision.in_collision(q, ob))
        compile_s, seconds, hits = time_compiled(check, jnp.asarray(q))
        m = args.numpy_batch
        tick = time.perf_counter()
        ref = numpy_in_collision(q[:m].astype(np.float64), boxes.astype(np.float64), 0.0)
        numpy_s = time.perf_counter() - tick
        agree = float(np.mean(np.asarray(hits[:m]) == ref))
        row = {
            "boxes": k,
            "batch": batch,
            "checks_per_s": batch / seconds,
            "numpy_checks_per_s": m / numpy_s,
            "vs_numpy": (batch / seconds) / (m / numpy_s),
            "colliding_fraction": float(np.mean(np.asarray(hits))),
            "agreement_with_numpy": agree,
            "compile_s": compile_s,
        }
        rows.append(row)
        print(
            f"{k:>3} boxes: {row['checks_per_s']:>14,.0f} checks/s  numpy {row['numpy_checks_per_s']:>10,.0f}  "
            f"x{row['vs_numpy']:.0f}  agree {agree:.4f}",
            flush=True,
        )
    record.update(results=rows, ratios={f"vs_numpy_{r['boxes']}_boxes": r["vs_numpy"] for r in rows})
    print(f"wrote {write(name, record, args.out)}")


if __name__ == "__main__":
    main()
