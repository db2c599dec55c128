"""Plan with the batched planners: `python -m mjxrl.plan panda|grid [key=value ...]`.

    python -m mjxrl.plan grid map=envs/omni/maps/lab.txt start=0,17 goal=8,0
    python -m mjxrl.plan panda planner=rrtc env=panda_cuboid n=64
    python -m mjxrl.plan panda planner=prm problems=problems.json out=result.json planner.nodes=512

Solves a batch of Panda reach problems in one compiled call and prints, per planner, the success
rate, the time per problem and the median path length, then one JSON object as the last line.

Keys:
  planner=rrt|rrtc|prm|lazyprm   (or several, comma separated; default rrtc)
  env=NAME     a Panda env (panda, panda_cuboid, ...): where random problems come from (default panda)
  n=64         random problems, drawn like the episodes of `mjxrl.evaluate` from seed=...
  seed=0
  problems=FILE  a JSON file of problems instead: {"problems": [{"start": [7], "target": [3],
               "boxes": [[cx, cy, cz, hx, hy, hz], ...], "spheres": [[x, y, z, r], ...],
               "capsules": [[ax, ay, az, bx, by, bz, r], ...], "floor": z or null}, ...]}
               (`out` files hold their problems in this form, so a batch can be solved again)
  out=FILE     write problems, per-problem results and paths as JSON
  planner.KEY=VALUE  any field of `mjxrl.planning.PlannerConfig` (nodes, step, radius, ...)

Grid keys (value iteration over the omni base's eight primitives, `mjxrl/planning/grid_vi.py`):
  map=FILE     an ASCII map (.txt: '#' occupied, '.' free, optional S and G marks) or a ROS
               map_server .yaml (PGM or PNG image), resampled to cell=0.25 m cells
  start=r,c goal=r,c   cells (row 0 on top); default: the map's S and G marks
  cell=0.25    m per planning cell (ROS maps)
  grid.KEY=VALUE  any field of `GridConfig` (discount, wall_penalty, long_bonus, step_cost, slip, tol, ...)
The last line is one JSON object: path ([row, col] cells from start to goal), primitives, cost,
iterations, solve_ms (the compiled solve, after compilation), reached.
"""

import dataclasses
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import envs  # noqa: F401  (quiet mujoco.mjx import, XLA flags)
from mjxrl import config
from mjxrl.geometry import collision
from mjxrl.planning import PLANNERS, PlannerConfig, env_problems, make_problem, solve
from mjxrl.registry import ENVS

DEFAULT_PLANNER = PlannerConfig()
KEYS = {"planner": "rrtc", "env": "panda", "n": "64", "seed": "0", "problems": None, "out": None}


def _setting(key: str, value: str, defaults, kind: str):
    """(name, value) of a `kind.NAME=VALUE` override of a config dataclass, cast by its default's type."""
    name = key.removeprefix(f"{kind}.")
    fields = [f.name for f in dataclasses.fields(defaults)]
    if name not in fields:
        raise config.ConfigError(f"unknown {kind} setting '{name}'; allowed: {', '.join(fields)}")
    cast = type(getattr(defaults, name))  # int or float, as the field's default
    try:
        return name, cast(value)
    except ValueError:
        raise config.ConfigError(f"{key} must be a number, got {value!r}") from None


def parse_args(argv: list[str]) -> tuple[dict, PlannerConfig]:
    if not argv or argv[0] != "panda":
        raise config.ConfigError(
            "the first argument names the planner family: python -m mjxrl.plan panda|grid [key=value ...]"
        )
    args, planner = dict(KEYS), {}
    for item in argv[1:]:
        key, eq, value = item.partition("=")
        if key.startswith("planner.") and eq:
            name, planner[name] = _setting(key, value, DEFAULT_PLANNER, "planner")
            continue
        if not eq or key not in KEYS:
            allowed = ", ".join([k + "=..." for k in KEYS] + ["planner.KEY=..."])
            raise config.ConfigError(f"unknown argument '{item}'; allowed: {allowed}")
        args[key] = value
    names = args["planner"].split(",")
    for name in names:
        if name not in PLANNERS:
            raise config.ConfigError(f"planner must be one of {', '.join(PLANNERS)}, got {name!r}")
    args["planner"] = names
    for key in ("n", "seed"):
        try:
            args[key] = int(args[key])
        except ValueError:
            raise config.ConfigError(f"{key} must be an integer, got {args[key]!r}") from None
    if args["n"] <= 0:
        raise config.ConfigError(f"n must be > 0, got {args['n']}")
    try:
        cfg = PlannerConfig(**planner)
    except ValueError as e:
        raise config.ConfigError(str(e)) from None
    return args, cfg


def reach_env(name: str):
    if name != "panda" and not name.startswith("panda_"):
        raise config.ConfigError(f"env must be a Panda env ({', '.join(n for n in ENVS.names() if 'panda' in n)})")
    try:
        entry = ENVS.get(name)
    except Exception as e:  # registry.UnknownName
        raise config.ConfigError(str(e)) from None
    return entry.factory(entry.config())


def _rows(x, width):
    return np.reshape(np.asarray(x if x is not None else [], np.float32), (-1, width))


def load_problems(path: Path, cfg: PlannerConfig, seed: int):
    """Problems of a JSON file, padded to common obstacle counts (far-away boxes) and batched."""
    if not path.is_file():
        raise config.ConfigError(f"problems file {path} does not exist")
    try:
        items = json.loads(path.read_text())["problems"]
        starts = np.asarray([p["start"] for p in items], np.float32).reshape(-1, 7)
        targets = np.asarray([p["target"] for p in items], np.float32).reshape(-1, 3)
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as e:
        raise config.ConfigError(
            f"{path}: expected {{'problems': [{{'start': [7], 'target': [3], ...}}]}} ({e})"
        ) from None
    parts = {"boxes": 6, "spheres": 4, "capsules": 7}
    arrays = {k: [_rows(p.get(k), w) for p in items] for k, w in parts.items()}
    # pad every kind to the largest count with primitives far from the robot
    far = {
        "boxes": [100, 100, 100, 0.01, 0.01, 0.01],
        "spheres": [100, 100, 100, 0.01],
        "capsules": [100, 100, 100, 100, 100, 100.1, 0.01],
    }
    padded = {}
    for kind, rows in arrays.items():
        most = max(r.shape[0] for r in rows)
        padded[kind] = np.stack([np.concatenate([r, np.tile(far[kind], (most - r.shape[0], 1))]) for r in rows])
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


def _cell(text: str, key: str) -> tuple[int, int]:
    parts = text.split(",")
    try:
        r, c = (int(p) for p in parts)
    except ValueError:
        raise config.ConfigError(f"{key} must be two integers 'row,col', got {text!r}") from None
    return r, c


def parse_grid_args(argv: list[str]) -> tuple[dict, object]:
    """(args, GridConfig) of `python -m mjxrl.plan grid ...`."""
    from mjxrl.planning import grid_vi

    args, values = {"map": None, "start": None, "goal": None, "cell": 0.25}, {}
    for item in argv:
        key, eq, value = item.partition("=")
        if key.startswith("grid.") and eq:
            name, values[name] = _setting(key, value, grid_vi.GridConfig(), "grid")
            continue
        if not eq or key not in args:
            allowed = ", ".join([k + "=..." for k in args] + ["grid.KEY=..."])
            raise config.ConfigError(f"unknown argument '{item}'; allowed: {allowed}")
        if key in ("start", "goal"):
            args[key] = _cell(value, key)
        elif key == "cell":
            try:
                args[key] = float(value)
            except ValueError:
                raise config.ConfigError(f"cell must be a number of metres, got {value!r}") from None
            if args[key] <= 0:
                raise config.ConfigError(f"cell must be > 0, got {value!r}")
        else:
            args[key] = value
    if args["map"] is None:
        raise config.ConfigError("map=FILE is required (an ASCII .txt map or a ROS map_server .yaml)")
    try:
        cfg = grid_vi.GridConfig(**values)
    except ValueError as e:
        raise config.ConfigError(str(e)) from None
    return args, cfg


def grid_main(argv: list[str]) -> int:
    from mjxrl.planning import grid_vi, maps

    try:
        args, cfg = parse_grid_args(argv)
        m = maps.load(args["map"], args["cell"])
        h, w = m.occupied.shape
        for key, mark in (("start", "S"), ("goal", "G")):
            if args[key] is None:
                if mark not in m.marks:
                    raise config.ConfigError(f"{key}=r,c is required: the map marks no {mark}")
                args[key] = m.marks[mark]
            r, c = args[key]
            if not (0 <= r < h and 0 <= c < w):
                raise config.ConfigError(
                    f"{key} {r},{c} lies outside the {h} x {w} map (rows 0..{h - 1}, cols 0..{w - 1})"
                )
            if m.occupied[r, c]:
                raise config.ConfigError(f"{key} {r},{c} is an occupied cell")
    except (config.ConfigError, maps.MapError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    occupied, goal = jnp.asarray(m.occupied), jnp.asarray(args["goal"], jnp.int32)
    tick = time.perf_counter()
    compiled = grid_vi.solve.lower(occupied, goal, cfg).compile()
    compile_ms = (time.perf_counter() - tick) * 1e3
    tick = time.perf_counter()
    sol = jax.block_until_ready(compiled(occupied, goal))
    solve_ms = (time.perf_counter() - tick) * 1e3
    path, moves, reached = grid_vi.extract_path(np.asarray(sol.policy), args["start"], args["goal"], cfg)
    cost = grid_vi.path_cost(m.occupied, path, moves, cfg)
    print(
        f"grid {h} x {w}: {'reached' if reached else 'no path to'} the goal in {len(moves)} primitives, "
        f"cost {cost:.3f}; "
        f"{int(sol.iterations)} iterations in {solve_ms:.2f} ms (compile {compile_ms:.0f} ms)"
    )
    record = {
        "path": path,
        "primitives": moves,
        "cost": cost,
        "iterations": int(sol.iterations),
        "solve_ms": solve_ms,
        "compile_ms": compile_ms,
        "reached": reached,
        "map": {"rows": h, "cols": w, "cell": m.cell},
        "config": dataclasses.asdict(cfg),
    }
    print(json.dumps(record))
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__.strip())
        return 0
    if argv and argv[0] == "grid":
        return grid_main(argv[1:])
    try:
        args, cfg = parse_args(argv)
        if args["problems"]:
            problems = load_problems(Path(args["problems"]), cfg, args["seed"])
        else:
            env = reach_env(args["env"])
            key_problems, key_starts = jax.random.split(jax.random.PRNGKey(args["seed"]))
            n = args["n"]
            problems = env_problems(env, jax.random.split(key_problems, n), jax.random.split(key_starts, n), cfg)
    except config.ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    n = problems.start.shape[0]
    keys = jax.random.split(jax.random.PRNGKey(args["seed"] + 1), n)
    report, per_problem = {}, {}
    for name in args["planner"]:
        tick = time.perf_counter()
        compiled = solve.lower(name, problems, keys, cfg).compile()
        compile_s = time.perf_counter() - tick
        tick = time.perf_counter()
        result = jax.block_until_ready(compiled(problems, keys))
        seconds = time.perf_counter() - tick
        report[name] = dict(summary(result, seconds, n), compile_seconds=round(compile_s, 2))
        r = report[name]
        jd = f"{r['median_jd']:.3f}" if r["median_jd"] is not None else "-"
        print(
            f"{name:>8}: success {r['success_rate']:.3f}  {r['ms_per_problem']:.2f} ms/problem  "
            f"{r['problems_per_second']:.0f} problems/s  median JD {jd} rad  (compile {compile_s:.1f} s)"
        )
        per_problem[name] = {
            "success": np.asarray(result.success).tolist(),
            "jd": [None if not np.isfinite(x) else float(x) for x in np.asarray(result.jd)],
            "cd": [None if not np.isfinite(x) else float(x) for x in np.asarray(result.cd)],
            "paths": [np.asarray(result.path[i, : int(result.length[i])]).tolist() for i in range(n)],
        }
    record = {"planners": report, "problems": n, "config": dataclasses.asdict(cfg)}
    if args["out"]:
        out = Path(args["out"])
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({**record, "problems": problems_json(problems), "results": per_problem}) + "\n")
    print(json.dumps(record))
    return 0


if __name__ == "__main__":
    sys.exit(main())
