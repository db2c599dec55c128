"""Grid value iteration: our jitted planner against plain NumPy value iteration, and the paper's figures.

    python benchmarks/grid_vi.py [--out DIR] [--name grid_vi] [--skip-numpy-1m]

Maps: the 18 x 9 lab map (`envs/omni/maps/lab.txt`, our layout of the paper's grid size), a
1000-cell office (40 x 25 cells: rooms, walls with doors, furniture), a 1000 x 1000 office (one
million cells) and a batch of 1024 different 1000-cell offices. Per map: the solve (from zeros to
the residual tolerance), a replan after an obstacle appears on the robot's path (warm start from
the previous values) and a local replan (only a window of 8 cells around the obstacle). Ours: one
compiled call each, timed after compilation (best of 3). NumPy: `numpy_grid_vi.py` (transition
tables by array slicing, value iteration by gathers), on the same maps in the same run; for the
batch, NumPy's time is that of 16 of the maps times 64.

Writes `<name>.json`: `"figures"` (solve_lab_ms, solve_1000_cells_ms, replan_1000_cells_ms,
local_replan_1000_cells_ms, solve_1m_cells_ms, replan_1m_cells_ms, local_replan_1m_cells_ms,
batch_1024_maps_ms, ...), `"numpy"` (the same figures), `"ratios"` (`vs_numpy`: NumPy's time over
ours, geometric mean over the solves; and per figure) and `"paper"` (2.5 s to solve 1000 cells,
< 0.15 s to update). Goals on an H100: solve and replan of 1000 cells <= 1 ms, 1M cells <= 100 ms.
"""

import math
import time
from pathlib import Path

from mjxrl import runtime  # noqa: E402

runtime.configure()  # before any JAX computation: XLA flags, matmul precision

# isort: split
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import numpy_grid_vi as ref  # noqa: E402
from common import arguments, header, time_compiled, write  # noqa: E402

from mjxrl import papers  # noqa: E402
from planners import grid_vi, maps  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# the navigation paper's figures (mjxrl.papers), in ms
PAPER = {
    "solve_1000_cells_ms": 1e3 * papers.NAVIGATION_VI["solve_1000_cells_s"],
    "replan_ms": 1e3 * papers.NAVIGATION_VI["update_s"],
}
WINDOW = 8


def office(h: int, w: int, seed: int, room: int = 10) -> np.ndarray:
    """An office floor: a wall every `room` cells with a door in every wall segment, and furniture."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((h, w), bool)
    for r in range(room, h - 1, room):
        occ[r, :] = True
        for c0 in range(0, w, room):
            d = c0 + rng.integers(1, max(2, min(room, w - c0) - 2))
            occ[r, d : d + 2] = False
    for c in range(room, w - 1, room):
        occ[:, c] = True
        for r0 in range(0, h, room):
            d = r0 + rng.integers(1, max(2, min(room, h - r0) - 2))
            occ[d : d + 2, c] = False
    n = int(0.04 * h * w)
    rr, cc = rng.integers(0, h - 1, n), rng.integers(0, w - 1, n)
    occ[rr, cc] = True
    occ[np.minimum(rr + 1, h - 1), cc] = True
    return occ


def endpoints(occ: np.ndarray) -> tuple[tuple[int, int], tuple[int, int]]:
    free = np.argwhere(~occ)
    return tuple(int(x) for x in free[0]), tuple(int(x) for x in free[-1])


def ours(occ: np.ndarray, goal, start, cfg: grid_vi.GridConfig) -> dict:
    o, g = jnp.asarray(occ), jnp.asarray(goal, jnp.int32)
    compile_s, solve_s, sol = time_compiled(lambda o, g: grid_vi.solve(o, g, cfg), o, g)
    path, _, reached = grid_vi.extract_path(np.asarray(sol.policy), start, goal, cfg)
    # an obstacle appears on the path, halfway
    block = path[len(path) // 2] if len(path) > 2 else path[-1]
    changed = occ.copy()
    r, c = block
    changed[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2] = True
    changed[goal], changed[start] = False, False
    ch = jnp.asarray(changed)
    _, replan_s, warm = time_compiled(lambda o, g, v: grid_vi.solve(o, g, cfg, init=v), ch, g, sol.values)
    center = jnp.asarray(block, jnp.int32)
    _, local_s, _ = time_compiled(
        lambda o, g, v, c: grid_vi.local_update(o, g, v, c, WINDOW, cfg), ch, g, sol.values, center
    )
    return {
        "cells": int(occ.size),
        "solve_ms": solve_s * 1e3,
        "compile_s": compile_s,
        "iterations": int(sol.iterations),
        "replan_ms": replan_s * 1e3,
        "replan_iterations": int(warm.iterations),
        "local_replan_ms": local_s * 1e3,
        "path_found": bool(reached),
        "changed": changed,
        "values": np.asarray(sol.values),
    }


def numpy_side(occ, goal, changed, values, cfg) -> dict:
    tick = time.perf_counter()
    v, _, iterations = ref.value_iteration(ref.build(occ, goal, cfg), occ, goal, cfg)
    solve_s = time.perf_counter() - tick
    tick = time.perf_counter()
    ref.value_iteration(ref.build(changed, goal, cfg), changed, goal, cfg, init=values)
    replan_s = time.perf_counter() - tick
    return {"solve_ms": solve_s * 1e3, "replan_ms": replan_s * 1e3, "iterations": iterations, "values": v}


def main() -> None:
    parser = arguments(__doc__, "grid_vi")
    parser.add_argument("--skip-numpy-1m", action="store_true", help="leave out NumPy on the 1M-cell map")
    args = parser.parse_args()
    cfg = grid_vi.GridConfig()
    record = header(args.name)
    record["config"] = {k: getattr(cfg, k) for k in cfg.__dataclass_fields__}
    maps_ = {
        "lab": maps.load(ROOT / "envs" / "omni" / "maps" / "lab.txt").occupied,
        "1000_cells": office(25, 40, 0),
        "1m_cells": office(1000, 1000, 1, room=40),
    }
    figures, numpy, detail = {}, {}, {}
    for name, occ in maps_.items():
        start, goal = endpoints(occ)
        mine = ours(occ, goal, start, cfg)
        changed, values = mine.pop("changed"), mine.pop("values")
        detail[name] = mine
        print(
            f"{name:>10}: {occ.shape[0]} x {occ.shape[1]}  solve {mine['solve_ms']:.3f} ms ({mine['iterations']} it)  "
            f"replan {mine['replan_ms']:.3f} ms  local {mine['local_replan_ms']:.3f} ms",
            flush=True,
        )
        key = name
        figures[f"solve_{key}_ms"] = mine["solve_ms"]
        figures[f"replan_{key}_ms"] = mine["replan_ms"]
        figures[f"local_replan_{key}_ms"] = mine["local_replan_ms"]
        if name == "1m_cells" and args.skip_numpy_1m:
            continue
        peer = numpy_side(occ, goal, changed, values, cfg)
        detail[name]["max_value_difference_vs_numpy"] = float(np.abs(peer.pop("values") - values).max())
        numpy[f"solve_{key}_ms"], numpy[f"replan_{key}_ms"] = peer["solve_ms"], peer["replan_ms"]
        print(
            f"{'numpy':>10}: solve {peer['solve_ms']:.1f} ms ({peer['iterations']} it)  "
            f"replan {peer['replan_ms']:.1f} ms",
            flush=True,
        )
    # 1024 different 1000-cell offices in one call
    batch = np.stack([office(25, 40, 100 + i) for i in range(1024)])
    goals = np.array([endpoints(m)[1] for m in batch])
    _, batch_s, sol = time_compiled(lambda o, g: grid_vi.solve_batch(o, g, cfg), jnp.asarray(batch), jnp.asarray(goals))
    figures["batch_1024_maps_ms"] = batch_s * 1e3
    figures["batch_per_map_us"] = batch_s * 1e6 / 1024
    tick = time.perf_counter()
    for i in range(16):
        ref.value_iteration(ref.build(batch[i], tuple(goals[i]), cfg), batch[i], tuple(goals[i]), cfg)
    numpy["batch_1024_maps_ms"] = (time.perf_counter() - tick) * 64 * 1e3
    print(
        f"     batch: 1024 maps in {batch_s * 1e3:.2f} ms (numpy, 16 x 64: {numpy['batch_1024_maps_ms']:.0f} ms)",
        flush=True,
    )
    ratios = {k: numpy[k] / figures[k] for k in numpy if figures.get(k)}
    solves = [v for k, v in ratios.items() if k.startswith("solve_") or k.startswith("batch_")]
    record.update(
        figures=figures,
        numpy=numpy,
        ratios={"vs_numpy": math.exp(np.mean(np.log(solves))), **{f"{k}_vs_numpy": v for k, v in ratios.items()}},
        maps=detail,
        paper=PAPER,
        window_cells=WINDOW,
        goals={"solve_1000_cells_ms": 1.0, "replan_1000_cells_ms": 1.0, "solve_1m_cells_ms": 100.0},
    )
    record["figures"]["solve_1000_cells_vs_paper"] = PAPER["solve_1000_cells_ms"] / figures["solve_1000_cells_ms"]
    print(f"wrote {write(args.name, record, args.out, args.overwrite)}")


if __name__ == "__main__":
    main()
