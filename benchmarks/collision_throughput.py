"""Configurations collision-checked per second: the Panda against k boxes, with self collision.

    python benchmarks/collision_throughput.py [--boxes 1 4 16 64] [--batch 1048576] [--out DIR] [--name NAME]

One check = forward kinematics, the sphere cover against k axis-aligned boxes and the floor, and
the capsule self-collision pairs (`robots.collision.in_collision`). The peer in the same run
is a vectorised NumPy implementation of the same model (same spheres, same pairs, checked equal on
the first configurations), on this machine's CPU. Writes `collision_throughput.json` (or `--name`),
one file per device: run it on the CPU and on the GPU.
"""

import time  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from common import arguments, header, time_compiled, write  # noqa: E402
from numpy_collision import numpy_in_collision  # noqa: E402

from mjxrl import runtime  # noqa: E402

runtime.configure()  # before any JAX computation: XLA flags, matmul precision
from robots import collision, panda  # noqa: E402


def random_boxes(k: int, rng) -> np.ndarray:
    centre = rng.uniform([0.2, -0.6, 0.0], [0.8, 0.6, 0.8], (k, 3))
    half = rng.uniform(0.02, 0.1, (k, 3))
    return np.concatenate([centre, half], axis=1).astype(np.float32)


def main() -> None:
    parser = arguments(__doc__, None)
    parser.add_argument("--boxes", type=int, nargs="+", default=[1, 4, 16, 64])
    parser.add_argument("--batch", type=int, default=None, help="configurations per call (1 M on GPU, 64 k on CPU)")
    parser.add_argument("--numpy-batch", type=int, default=4096)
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
    print(f"wrote {write(name, record, args.out, args.overwrite)}")


if __name__ == "__main__":
    main()
