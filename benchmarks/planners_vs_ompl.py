"""Our batched planners against OMPL on the same problems: success, time, throughput, path length.

    python benchmarks/planners_vs_ompl.py [--sets panda panda_cuboid ...] [--n 1024] [--n-ompl 32]
                                  [--time-limit 1.0] [--workers 8] [--out DIR] [--name planners]

Problem sets: `panda` (the thesis' random configurations) and the five obstacle scenes, `n` problems
each, drawn like `mjxrl.evaluate`'s episodes (target, obstacles, start walk) from a fixed seed; goal
configurations from our batched IK, shared with OMPL. Ours: each planner solves the whole set as
`plan panda` does (`batches.solve_batches`: one vmapped call on a GPU, the loop layout's calls on one
thread a core on a CPU; timed after compilation, best of two), every returned path re-checked densely
(0.002 rad, no margin). OMPL (`pip install ompl`, one core per problem, `--workers` problems at once in
separate processes): RRT and RRTConnect with the same step, goal bias, edge resolution, margin and
goal configurations, on the first `n_ompl` problems of each set, with a
numba-compiled validity checker on the same collision model (`ompl_peer.py`); paths simplified by
OMPL's simplifier, ours by our shortcutting. No OMPL peer for PRM and Lazy PRM: the bindings have
no LazyPRM, and their PRM (which grows its roadmap in a second thread) dead-locks on a Python
validity checker.

Writes `<name>.json`: per set and planner both sides' figures, and `"ratios"`:
throughput_vs_ompl (our problems/s over OMPL's on one core: geometric mean over sets and planners),
throughput_vs_ompl_host (the same over OMPL on the whole host: `--workers` problems at once, at most
one a core, each in its own measured time),
success_vs_ompl (our success rate over OMPL's on the same problems), path_jd_vs_ompl (median over
problems both solved of our JD over OMPL's).
"""

import math
import multiprocessing
import os
import time

from mjxrl import runtime  # noqa: E402

runtime.configure()  # before any JAX computation: XLA flags, matmul precision

# isort: split
import jax  # noqa: E402
import numpy as np  # noqa: E402
from common import arguments, header, require, write  # noqa: E402
from numpy_collision import model_constants  # noqa: E402
from ompl_peer import CHECKER, solve_set  # noqa: E402
from ompl_peer import PLANNERS as OMPL_PLANNERS  # noqa: E402

from mjxrl.planning import reach_env  # noqa: E402
from planners.sampling import PLANNERS, PlannerConfig, Result, batches, dense_path_free, env_problems  # noqa: E402
from robots import panda  # noqa: E402

SETS = ["panda", "panda_cuboid", "panda_pole", "panda_wall", "panda_stick", "panda_poles"]
SEED = 20_000_003


BOXES = 2  # every set's boxes padded to this many (far away), so each planner compiles once
FAR_BOX = [100.0, 100.0, 100.0, 0.01, 0.01, 0.01]
_dense = jax.jit(jax.vmap(dense_path_free))


def pad_boxes(problems):
    boxes = problems.obstacles.boxes
    n, k = boxes.shape[0], boxes.shape[1]
    if k > BOXES:
        raise ValueError(f"a set has {k} boxes; raise BOXES")
    far = jax.numpy.broadcast_to(jax.numpy.asarray(FAR_BOX, boxes.dtype), (n, BOXES - k, 6))
    return problems._replace(obstacles=problems.obstacles._replace(boxes=jax.numpy.concatenate([boxes, far], 1)))


def dense_check(result, problems) -> np.ndarray:
    """[B] bool: each successful path free under the dense re-check (failed ones count as free)."""
    longest = max(int(np.max(np.asarray(result.length))), 2)
    bucket = 1 << (longest - 1).bit_length()  # a power of two: few shapes, few compilations
    paths = result.path[:, : min(bucket, result.path.shape[1])]
    free = _dense(paths, result.length, problems.obstacles)
    return np.asarray(free) | ~np.asarray(result.success)


def ours(name, problems, keys, cfg) -> tuple[dict, object]:
    """Our planner on the set as `plan panda` runs it (`batches.solve_batches`: on a CPU one thread a
    core, problems one after another in each), timed after compilation, best of two."""
    best, compile_s = math.inf, None
    for _ in range(3):  # the first call compiles (its time apart), the best of the other two is timed
        out, fitted, seconds = batches.solve_batches(name, problems, keys, cfg, batches.budget_bytes())
        if compile_s is None:
            compile_s = fitted.compile_seconds
        else:
            best = min(best, seconds)
    result = Result(*(jax.numpy.asarray(x) for x in out))
    n = problems.start.shape[0]
    success = np.asarray(result.success)
    free = dense_check(result, problems)
    return {
        "success_rate": float(success.mean()),
        "ms_per_problem": 1e3 * best / n,
        "problems_per_second": n / best,
        "batch_seconds": best,
        "compile_seconds": compile_s,
        "median_jd": float(np.median(np.asarray(result.jd)[success])) if success.any() else None,
        "paths_free_dense": bool(free.all()),
        "paths_failing_dense": int((~free).sum()),
    }, result


def ompl_jobs(set_name, problems, cfg, n_ompl, planner, time_limit, workers, model) -> list[dict]:
    p = jax.device_get(problems)
    items = []
    for i in range(n_ompl):
        goals = np.asarray(p.goals[i])[np.asarray(p.goal_ok[i])]
        items.append(
            {
                "start": np.asarray(p.start[i]),
                "goals": goals,
                "boxes": np.asarray(p.obstacles.boxes[i]),
                "floor": float(p.obstacles.floor[i]),
                "index": i,
            }
        )
    chunks = [items[k::workers] for k in range(workers)]
    settings = {k: getattr(cfg, k) for k in ("step", "goal_bias", "neighbours", "radius", "resolution", "margin")}
    return [
        {
            "set": set_name,
            "planner": planner,
            "problems": c,
            "config": settings,
            "model": model,
            "q_min": panda.Q_MIN,
            "q_max": panda.Q_MAX,
            "time_limit": time_limit,
        }
        for c in chunks
        if c
    ]


def main() -> None:
    parser = arguments(__doc__, "planners")
    parser.add_argument("--sets", nargs="+", choices=SETS, default=SETS)
    parser.add_argument("--planners", nargs="+", choices=list(PLANNERS), default=list(PLANNERS))
    parser.add_argument("--n", type=int, default=1024)
    parser.add_argument("--n-ompl", type=int, default=32)
    parser.add_argument("--time-limit", type=float, default=1.0, help="OMPL's seconds per problem")
    parser.add_argument("--workers", type=int, default=8, help="OMPL problems solved at once (processes)")
    args = parser.parse_args()
    if args.n < 1 or not 0 <= args.n_ompl <= args.n or args.workers < 1 or args.time_limit <= 0:
        parser.error("need --n >= 1, 0 <= --n-ompl <= --n, --workers >= 1, --time-limit > 0")
    if args.n_ompl:
        require("ompl", "bench", "the OMPL peer (--n-ompl 0 runs ours alone)")
    cfg = PlannerConfig()
    record = header(args.name)
    record["ompl_checker"] = CHECKER
    record.update(
        config={k: getattr(cfg, k) for k in cfg.__dataclass_fields__},
        n=args.n,
        n_ompl=args.n_ompl,
        ompl_time_limit=args.time_limit,
        sets={},
    )
    model = model_constants()
    host = min(args.workers, batches.cores())
    jax.devices()  # this process keeps the accelerator; the OMPL workers (spawned below) must not take it
    os.environ["JAX_PLATFORMS"] = "cpu"
    pool = multiprocessing.get_context("spawn").Pool(args.workers)
    del os.environ["JAX_PLATFORMS"]
    for set_name in args.sets:
        env = reach_env(set_name)
        k_problems, k_starts, k_plan = jax.random.split(jax.random.PRNGKey(SEED), 3)
        tick = time.perf_counter()
        problems = jax.block_until_ready(
            pad_boxes(env_problems(env, jax.random.split(k_problems, args.n), jax.random.split(k_starts, args.n), cfg))
        )
        row = {
            "goal_set_seconds": time.perf_counter() - tick,
            "goal_set_found": float(np.asarray(problems.goal_ok).any(1).mean()),
            "planners": {},
        }
        keys = jax.random.split(k_plan, args.n)
        for name in args.planners:
            mine, result = ours(name, problems, keys, cfg)
            entry = {"ours": mine}
            if name in OMPL_PLANNERS and args.n_ompl:
                jobs = ompl_jobs(set_name, problems, cfg, args.n_ompl, name, args.time_limit, args.workers, model)
                parts = pool.map(solve_set, jobs)
                index = [p["index"] for job in jobs for p in job["problems"]]
                merged = {k: [v for part in parts for v in part[k]] for k in ("success", "seconds", "jd")}
                order = np.argsort(index)
                success = np.asarray(merged["success"])[order]
                seconds = np.asarray(merged["seconds"])[order]
                jd = np.asarray([np.nan if x is None else x for x in merged["jd"]])[order]
                our_success = np.asarray(result.success)[: args.n_ompl]
                our_jd = np.asarray(result.jd)[: args.n_ompl]
                both = success & our_success
                entry["ompl"] = {
                    "success_rate": float(success.mean()),
                    "median_ms": 1e3 * float(np.median(seconds)),
                    "mean_ms": 1e3 * float(np.mean(seconds)),
                    "problems_per_second": 1.0 / float(np.mean(seconds)),
                    # the whole host: `workers` problems at once (at most one a core), each at its own time
                    "host_workers": host,
                    "host_problems_per_second": host / float(np.mean(seconds)),
                    "median_jd": float(np.median(jd[success])) if success.any() else None,
                }
                entry["ours_on_ompl_problems"] = {
                    "success_rate": float(our_success.mean()),
                    "median_jd": float(np.median(our_jd[our_success])) if our_success.any() else None,
                }
                entry["throughput_vs_ompl"] = mine["problems_per_second"] / entry["ompl"]["problems_per_second"]
                host_rate = entry["ompl"]["host_problems_per_second"]
                entry["throughput_vs_ompl_host"] = mine["problems_per_second"] / host_rate
                entry["success_vs_ompl"] = float(our_success.mean()) / max(float(success.mean()), 1e-9)
                entry["jd_ratios"] = (our_jd[both] / jd[both]).tolist()
            row["planners"][name] = entry
            record["sets"][set_name] = row  # written after every planner: a cut-off run keeps what it measured
            record["ratios"] = ratios(record)
            write(args.name, record, args.out, args.overwrite)
            o = entry.get("ompl", {})
            print(
                f"{set_name:>13} {name:>8}: ours {mine['success_rate']:.3f} {mine['ms_per_problem']:.3f} ms/problem"
                f" dense-free {mine['paths_free_dense']}"
                + (f" | ompl {o['success_rate']:.3f} {o['median_ms']:.1f} ms median" if o else ""),
                flush=True,
            )
    pool.close()
    print(f"wrote {write(args.name, record, args.out, args.overwrite)}")


def _geomean(entries, key):
    values = [e[key] for e in entries if key in e]
    return math.exp(np.mean([math.log(v) for v in values])) if values else None


def ratios(record: dict) -> dict:
    """The headline ratios over every (set, planner) pair with an OMPL peer."""
    entries = [e for row in record["sets"].values() for e in row["planners"].values() if "ompl" in e]
    if not entries:
        return {}
    jd = [r for e in entries for r in e["jd_ratios"]]
    per_planner = {}
    for name in OMPL_PLANNERS:
        mine = [e for row in record["sets"].values() for n, e in row["planners"].items() if n == name and "ompl" in e]
        if mine:
            per_planner[name] = {
                "throughput_vs_ompl": math.exp(np.mean([math.log(e["throughput_vs_ompl"]) for e in mine])),
                "throughput_vs_ompl_host": _geomean(mine, "throughput_vs_ompl_host"),
                "success_vs_ompl": float(np.mean([e["ours_on_ompl_problems"]["success_rate"] for e in mine]))
                / max(float(np.mean([e["ompl"]["success_rate"] for e in mine])), 1e-9),
                "path_jd_vs_ompl": float(np.median([r for e in mine for r in e["jd_ratios"]])) if mine else None,
            }
    return {
        "throughput_vs_ompl": math.exp(np.mean([math.log(e["throughput_vs_ompl"]) for e in entries])),
        "throughput_vs_ompl_host": _geomean(entries, "throughput_vs_ompl_host"),
        "success_vs_ompl": float(np.mean([e["ours_on_ompl_problems"]["success_rate"] for e in entries]))
        / max(float(np.mean([e["ompl"]["success_rate"] for e in entries])), 1e-9),
        "path_jd_vs_ompl": float(np.median(jd)) if jd else None,
        "per_planner": per_planner,
    }


if __name__ == "__main__":
    main()
