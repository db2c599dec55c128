"""Batched planning, the library of `python -m mjxrl.plan` (which prints; this module prints nothing):
Panda problems from an env (`panda_problems`) or a file (`load_problems`), solved by the sampling
planners in one compiled call, in batches where memory asks (`solve`); value iteration on a grid map
(`load_map`, `grid`).

    from mjxrl import planning, runtime
    runtime.configure()
    record = planning.solve(planning.panda_problems("panda_cuboid", n=32), planners=("rrtc", "prm"))
    record["planners"]["rrtc"]["success_rate"], record["results"]["rrtc"]["paths"][0]

Problems files: {"problems": [{"start": [7], "target": [3], "boxes": [[cx, cy, cz, hx, hy, hz], ...],
"spheres": [[x, y, z, r], ...], "capsules": [[ax, ay, az, bx, by, bz, r], ...], "floor": z or null}, ...]}
(`out` files hold their problems in this form, so a batch can be solved again).
"""

import dataclasses
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mjxrl.errors import UsageError, parse_cell, required
from mjxrl.registry import ENVS
from planners import grid_vi, maps
from planners.sampling import PLANNERS, PlannerConfig, batches, env_problems, make_problem
from robots import collision


def reach_env(name: str):
    if name != "panda" and not name.startswith("panda_"):
        raise UsageError(f"env must be a Panda env ({', '.join(n for n in ENVS.names() if 'panda' in n)})")
    try:
        entry = ENVS.get(name)
    except Exception as e:  # registry.UnknownName
        raise UsageError(str(e)) from None
    return entry.factory(entry.config())


def _rows(x, width):
    return np.reshape(np.asarray(x if x is not None else [], np.float32), (-1, width))


FORMAT = "{'problems': [{'start': [7 angles], 'target': [x, y, z], 'boxes': [[6], ...], ...}]}"


def _numbers(value, shape: tuple, where: str) -> np.ndarray:
    """`value` as finite float32 numbers of `shape` (-1: any count), or a UsageError naming `where`."""
    try:
        if isinstance(value, str) or (isinstance(value, list) and any(isinstance(v, str | bool) for v in value)):
            raise ValueError
        array = np.asarray(value if value is not None else [], np.float32)
        array = array.reshape(shape)
    except (TypeError, ValueError):
        want = " x ".join("N" if n == -1 else str(n) for n in shape)
        raise UsageError(f"{where} must be {want} numbers, got {json.dumps(value)[:80]}") from None
    if not np.all(np.isfinite(array)):
        raise UsageError(f"{where} must be finite numbers, got {json.dumps(value)[:80]}")
    return array


def load_problems(path: Path, cfg: PlannerConfig, seed: int):
    """Problems of a JSON file, padded to common obstacle counts (far-away boxes) and batched; every value
    checked first (one line naming the problem and the key)."""
    if not path.is_file():
        raise UsageError(f"problems file {path} does not exist")
    try:
        items = json.loads(path.read_text())["problems"]
    except (KeyError, TypeError, ValueError) as e:
        raise UsageError(f"{path}: expected {FORMAT} ({e})") from None
    if not isinstance(items, list) or not items or not all(isinstance(p, dict) for p in items):
        raise UsageError(f"{path}: 'problems' must be a non-empty list of {{'start': ..., 'target': ...}}")
    for i, p in enumerate(items):
        missing = [k for k in ("start", "target") if k not in p]
        if missing:
            raise UsageError(f"{path}: problem {i} has no '{missing[0]}'; expected {FORMAT}")
    starts = np.stack([_numbers(p["start"], (7,), f"{path}: problem {i}'s start") for i, p in enumerate(items)])
    targets = np.stack([_numbers(p["target"], (3,), f"{path}: problem {i}'s target") for i, p in enumerate(items)])
    parts = {"boxes": 6, "spheres": 4, "capsules": 7}
    arrays = {
        k: [_numbers(p.get(k), (-1, w), f"{path}: problem {i}'s {k}") for i, p in enumerate(items)]
        for k, w in parts.items()
    }
    for i, p in enumerate(items):
        if p.get("floor") is not None:
            _numbers(p["floor"], (), f"{path}: problem {i}'s floor")
    # every kind padded to the largest count (collision.Obstacles.pad: rows far from the robot)
    padded = {}
    for kind, rows in arrays.items():
        most = max(r.shape[0] for r in rows)
        padded[kind] = np.stack([collision.Obstacles.pad(r, kind, most) for r in rows])
    floors = np.asarray([-np.inf if p.get("floor") is None else p["floor"] for p in items], np.float32)
    obstacles = collision.Obstacles(
        jnp.asarray(padded["boxes"]),
        jnp.asarray(padded["spheres"]),
        jnp.asarray(padded["capsules"]),
        jnp.asarray(floors),
    )
    keys = jax.random.split(jax.random.PRNGKey(seed), len(items))
    return jax.jit(jax.vmap(lambda s, t, o, k: make_problem(s, t, o, k, cfg)))(starts, targets, obstacles, keys)


def problems_json(problems) -> list[dict]:
    ob = jax.device_get(problems.obstacles)
    out = []
    for i in range(problems.start.shape[0]):
        floor = float(ob.floor[i])
        out.append(
            {
                "start": np.asarray(problems.start[i]).tolist(),
                "target": np.asarray(problems.target[i]).tolist(),
                "boxes": np.asarray(ob.boxes[i]).tolist(),
                "spheres": np.asarray(ob.spheres[i]).tolist(),
                "capsules": np.asarray(ob.capsules[i]).tolist(),
                "floor": None if not np.isfinite(floor) else floor,
            }
        )
    return out


def summary(result, seconds: float, n: int) -> dict:
    success = np.asarray(result.success)
    jd = np.asarray(result.jd)
    return {
        "success_rate": float(success.mean()),
        "problems": n,
        "batch_seconds": round(seconds, 4),
        "ms_per_problem": 1e3 * seconds / n,
        "problems_per_second": n / seconds,
        "median_jd": float(np.median(jd[success])) if success.any() else None,
        "median_cd": float(np.median(np.asarray(result.cd)[success])) if success.any() else None,
        "median_iterations": float(np.median(np.asarray(result.iterations))),
    }


def grid_endpoints(m, start: tuple | None, goal: tuple | None) -> tuple[tuple, tuple]:
    """The start and goal cells (the map's S and G marks where not given), checked against the map."""
    h, w = m.occupied.shape
    cells = []
    for key, cell, mark in (("start", start, "S"), ("goal", goal, "G")):
        if cell is None:
            if mark not in m.marks:
                raise UsageError(f"{key}=r,c is required: the map marks no {mark}")
            cell = m.marks[mark]
        r, c = cell
        if not (0 <= r < h and 0 <= c < w):
            raise UsageError(f"{key} {r},{c} lies outside the {h} x {w} map (rows 0..{h - 1}, cols 0..{w - 1})")
        if m.occupied[r, c]:
            raise UsageError(f"{key} {r},{c} is an occupied cell")
        cells.append(tuple(cell))
    return cells[0], cells[1]


LARGE_GRID = 250_000  # cells from which a map's solve takes about 0.2 s or more on a 2-core CPU


def load_map(path: Path, cell: float = 0.25) -> maps.Map:
    """An ASCII .txt map or a ROS map_server .yaml at `cell` m per planning cell; one line if it is not one."""
    try:
        return maps.load(path, cell)
    except maps.MapError as e:
        raise UsageError(str(e)) from None


def grid(
    m: maps.Map, start: tuple | None = None, goal: tuple | None = None, cfg: grid_vi.GridConfig | None = None
) -> dict:
    """Value iteration on the map `m` (`load_map`) from `start` to `goal` ((row, col); the map's S and
    G marks where not given): the record (path, primitives, cost, iterations, solve_ms, compile_ms,
    reached, map, config). A goal the start cannot reach gives reached false and the start alone."""
    cfg = cfg or grid_vi.GridConfig()
    start, goal_cell = grid_endpoints(m, start, goal)
    h, w = m.occupied.shape
    occupied, goal = jnp.asarray(m.occupied), jnp.asarray(goal_cell, jnp.int32)
    tick = time.perf_counter()
    compiled = grid_vi.solve.lower(occupied, goal, cfg).compile()
    compile_ms = (time.perf_counter() - tick) * 1e3
    tick = time.perf_counter()
    sol = jax.block_until_ready(compiled(occupied, goal))
    solve_ms = (time.perf_counter() - tick) * 1e3
    path, moves, reached = grid_vi.extract_path(np.asarray(sol.policy), start, goal_cell, cfg)
    cost = grid_vi.path_cost(m.occupied, path, moves, cfg) if reached else None
    return {
        "path": path if reached else [list(start)],
        "primitives": moves if reached else [],
        "cost": cost,
        "iterations": int(sol.iterations),
        "solve_ms": solve_ms,
        "compile_ms": compile_ms,
        "reached": reached,
        "start": list(start),
        "goal": list(goal_cell),
        "map": {"rows": h, "cols": w, "cell": m.cell},
        "config": dataclasses.asdict(cfg),
    }


def panda_problems(env: str = "panda", n: int = 64, seed: int = 0, cfg: PlannerConfig | None = None):
    """`n` random problems of the Panda env `env` (panda, panda_cuboid, ...), drawn as the episodes of
    `mjxrl.evaluate` are from `seed`: a batch for `solve`."""
    if n <= 0:
        raise UsageError(f"n must be > 0, got {n}")
    cfg = cfg or PlannerConfig()
    reach = reach_env(env)
    key_problems, key_starts = jax.random.split(jax.random.PRNGKey(seed))
    return env_problems(reach, jax.random.split(key_problems, n), jax.random.split(key_starts, n), cfg)


def stages(problems, planners: tuple[str, ...]) -> list[tuple[str, int]]:
    """The stages `solve` goes through with their units, for `mjxrl.progress.Rates.forecast` and a progress."""
    return [(f"{name} planning", problems.start.shape[0]) for name in planners]


def solve(
    problems,
    planners: tuple[str, ...] = ("rrtc",),
    cfg: PlannerConfig | None = None,
    seed: int = 0,
    memory_gb: float | None = None,
    progress=None,
) -> dict:
    """A batch of Panda problems (`panda_problems`, `load_problems`) solved by each of `planners`, in one
    compiled call where it fits `memory_gb` (default: 4 on a CPU, half a GPU's memory), else in equal
    batches that do (`planners.sampling.batches`). `progress(stage, done, total)` is called as batches
    end (`stages` names them). The record: per planner its summary (success_rate, ms_per_problem,
    median_jd, compile_seconds, batch, call_gb, ...) under "planners", per planner and problem the
    success, JD, CD and path under "results", the problem count and the planner config."""
    unknown = [p for p in planners if p not in PLANNERS]
    if unknown or not planners:
        raise UsageError(f"planner must be one or more of {', '.join(PLANNERS)}, got {','.join(planners)!r}")
    if memory_gb is not None and not memory_gb > 0:
        raise UsageError(f"memory_gb must be > 0 (GB), got {memory_gb}")
    cfg = cfg or PlannerConfig()
    n = problems.start.shape[0]
    keys = jax.random.split(jax.random.PRNGKey(seed + 1), n)
    budget = batches.budget_bytes(memory_gb)
    report, per_problem = {}, {}
    for name in planners:
        each = None if progress is None else (lambda d, t, name=name: progress(f"{name} planning", d, t))
        result, fitted, seconds = batches.solve_batches(name, problems, keys, cfg, budget, progress=each)
        report[name] = dict(
            summary(result, seconds, n),
            compile_seconds=round(fitted.compile_seconds, 2),
            batch=fitted.size,
            calls=-(-n // fitted.size),
            call_gb=round(fitted.bytes / batches.GIB, 3),
        )
        per_problem[name] = {
            "success": np.asarray(result.success).tolist(),
            "jd": [None if not np.isfinite(x) else float(x) for x in np.asarray(result.jd)],
            "cd": [None if not np.isfinite(x) else float(x) for x in np.asarray(result.cd)],
            "paths": [np.asarray(result.path[i, : int(result.length[i])]).tolist() for i in range(n)],
        }
    return {"planners": report, "problems": n, "config": dataclasses.asdict(cfg), "results": per_problem}


# The keys of `python -m mjxrl.plan panda` and `plan grid`.


@dataclasses.dataclass(frozen=True)
class PandaArgs:
    planner: tuple[str, ...] = ("rrtc",)  # rrt, rrtc, prm, lazyprm (several: comma separated)
    env: str = "panda"  # a Panda env (panda, panda_cuboid, ...): where random problems come from
    n: int = 64  # random problems, drawn like the episodes of mjxrl.evaluate from seed
    seed: int = 0
    problems: Path | None = None  # a JSON file of problems instead (see mjxrl.planning)
    out: Path | None = None  # write problems, per-problem results and paths as JSON
    memory_gb: float | None = None  # GB a compiled call may use (default: 4 on a CPU, half a GPU's memory)

    def __post_init__(self):
        unknown = [p for p in self.planner if p not in PLANNERS]
        if unknown or not self.planner:
            raise ValueError(f"planner must be one or more of {', '.join(PLANNERS)}, got {','.join(self.planner)!r}")
        if self.n <= 0:
            raise ValueError(f"n must be > 0, got {self.n}")
        if self.memory_gb is not None and not self.memory_gb > 0:
            raise ValueError(f"memory_gb must be > 0 (GB), got {self.memory_gb}")


@dataclasses.dataclass(frozen=True)
class GridArgs:
    map: Path = required("FILE")  # an ASCII .txt map or a ROS map_server .yaml
    start: str | None = None  # r,c (row 0 on top); default: the map's S mark
    goal: str | None = None  # r,c; default: the map's G mark
    cell: float = 0.25  # m per planning cell (ROS maps are resampled to it)

    def __post_init__(self):
        for key in ("start", "goal"):
            if getattr(self, key) is not None:
                parse_cell(getattr(self, key), key)
        if self.cell <= 0:
            raise ValueError(f"cell must be > 0, got {self.cell}")


def grid_line(record: dict) -> str:
    """What `plan grid` says of a solve: the path found, or why there is none."""
    h, w = record["map"]["rows"], record["map"]["cols"]
    timing = f"{record['iterations']} iterations in {record['solve_ms']:.2f} ms (compile {record['compile_ms']:.0f} ms)"
    if record["reached"]:
        moves = len(record["primitives"])
        return f"grid {h} x {w}: reached the goal in {moves} primitives, cost {record['cost']:.3f}; {timing}"
    (r0, c0), (r1, c1) = record["start"], record["goal"]
    return (
        f"no path: the goal {r1},{c1} cannot be reached from {r0},{c0} on this {h} x {w} map (walls or "
        f"occupied cells close it off); {timing}"
    )


def planner_line(name: str, r: dict) -> str:
    """What `plan panda` says of a planner's summary (`solve`'s record["planners"][name])."""
    jd = f"{r['median_jd']:.3f}" if r["median_jd"] is not None else "-"
    return (
        f"{name:>8}: success {r['success_rate']:.3f}  {r['ms_per_problem']:.2f} ms/problem  "
        f"{r['problems_per_second']:.0f} problems/s  median JD {jd} rad  (compile "
        f"{r['compile_seconds']:.1f} s; {r['calls']} call(s) of {r['batch']}, {r['call_gb']:.2f} GB each)"
    )
