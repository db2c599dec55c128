"""Hierarchical navigation with the base's footprint: the learned primitives against the drive-kinematics
controller on the same runs, on the lab map and the office map.

    python benchmarks/navigation.py [--runs N] [--variant no_payload] [--library DIR] [--out DIR] [--name navigation]

Per map (`envs/omni/maps/lab.txt` with 2 hidden obstacles a run, `office.yaml` with 3): `--runs` runs
with random start and goal cells the base (a 0.185 m disc) can stand in, the hidden obstacles on each
run's first planned path (`mjxrl.navigation.draw_runs`, seed 0: the same runs for both controllers);
each controller drives them through `mjxrl.navigation.navigate` (plan on the inflated map, the disc
checked against the true map at every control step). Writes `<name>.json`: per map and controller
success_rate, outcomes, time_to_goal_s, final_error_m, replans and replan latency, and the time to
goal of the learned primitives over the controller's on the runs both finished; `<name>.png`, the
first run on the office map the learned primitives finished. Goal (issue 18): success >= 0.97 and no
collision with the learned primitives, 256 runs a map.
"""

import sys
import time
from pathlib import Path

from mjxrl import runtime  # noqa: E402

runtime.configure()

# isort: split
import numpy as np  # noqa: E402
from common import arguments, header, write  # noqa: E402

from mjxrl import curves, navigation, primitives  # noqa: E402
from mjxrl.errors import UsageError  # noqa: E402
from planners import grid_vi, maps  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MAPS = {"lab": ("lab.txt", 2), "office": ("office.yaml", 3)}


def main() -> None:
    parser = arguments(__doc__, "navigation")
    parser.add_argument("--runs", type=int, default=256)
    parser.add_argument("--variant", default="no_payload", help="the learned primitives: a library variant")
    parser.add_argument(
        "--library", type=Path, default=primitives.LIBRARY, help="the primitive library (default: the shipped bundles)"
    )
    args = parser.parse_args()
    if args.runs < 1:
        print("error: --runs must be >= 1", file=sys.stderr)
        sys.exit(2)
    cfg = grid_vi.GridConfig()
    try:
        learned = primitives.load(args.variant, args.library)
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    controllers = {"learned": learned, "kinematic": primitives.kinematic()}
    where = args.library.resolve()
    library = str(where.relative_to(ROOT)) if where.is_relative_to(ROOT) else str(where)
    record = {**header(args.name), "runs": args.runs, "variant": args.variant, "library": library, "maps": {}}
    for name, (file, obstacles) in MAPS.items():
        m = maps.load(ROOT / "envs" / "omni" / "maps" / file)
        nav = navigation.NavigateArgs(map=Path(file), n=args.runs, obstacles=obstacles)
        starts, goals, hidden = navigation.draw_runs(m, nav, cfg)
        entry = {"map": file, "hidden_obstacles_per_run": obstacles, "sensing_m": nav.sensing, "radius_m": nav.radius}
        per_run = {}
        for key, lib in controllers.items():
            tick = time.perf_counter()
            res = navigation.navigate(
                m,
                lib.act,
                lib.env,
                starts,
                goals,
                hidden,
                cfg,
                sensing=nav.sensing,
                max_primitives=nav.max_primitives,
                radius=nav.radius,
            )
            per_run[key] = res.pop("per_run")
            entry[key] = {**res, "seconds": round(time.perf_counter() - tick, 2)}
            print(f"{name} {key}: success {res['success_rate']:.3f} {res['outcomes']}", flush=True)
        both = [
            i
            for i in range(args.runs)
            if per_run["learned"][i]["outcome"] == per_run["kinematic"][i]["outcome"] == "success"
        ]
        if both:
            t = {k: np.mean([per_run[k][i]["time_to_goal_s"] for i in both]) for k in per_run}
            entry["runs_both_finished"] = len(both)
            entry["time_to_goal_learned_over_kinematic"] = float(t["learned"] / t["kinematic"])
        record["maps"][name] = entry
        if name == "office":
            done = [r for r in per_run["learned"] if r["outcome"] == "success"]
            if done:
                args.out.mkdir(parents=True, exist_ok=True)
                curves.navigation(m, done[0], args.out / f"{args.name}.png")
        write(args.name, record, args.out, args.overwrite)  # after every map
    learned = [record["maps"][k]["learned"] for k in MAPS]
    record["goal_met"] = all(r["success_rate"] >= 0.97 and r["outcomes"]["collision"] == 0 for r in learned)
    path = write(args.name, record, args.out, args.overwrite)
    print(f"-> {path}")


if __name__ == "__main__":
    main()
