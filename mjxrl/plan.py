"""Plan with the batched planners: `python -m mjxrl.plan panda|grid [key=value ...]`.

    python -m mjxrl.plan grid map=envs/omni/maps/lab.txt start=0,17 goal=8,0
    python -m mjxrl.plan panda planner=rrtc env=panda_cuboid n=64
    python -m mjxrl.plan panda planner=prm problems=problems.json out=result.json planner.roadmap_nodes=512

Solves a batch of Panda reach problems in one compiled call (in equal batches where one call would
need more than memory_gb; 4 GB on a CPU by default) and prints, per planner, the success rate, the
time per problem and the median path length, then one JSON object as the last line. What it will
cost is said first; progress lines on stderr move every few seconds.

Problems files: see `mjxrl.planning` (`out` files hold their problems in that form, so a batch can be
solved again).

Grid: value iteration over the omni base's eight primitives (`planners/grid_vi.py`) on an ASCII map
(.txt: '#' occupied, '.' free, optional S and G marks) or a ROS map_server .yaml (PGM or PNG). The
last line is one JSON object: path ([row, col] cells from start to goal), primitives, cost,
iterations, solve_ms (the compiled solve, after compilation), reached. A goal the start cannot reach
exits with status 1 (reached false).
"""

import dataclasses
import json
import sys
from pathlib import Path

from mjxrl import cli, planning, runtime
from mjxrl.progress import Progress, Rates
from planners import grid_vi
from planners.sampling import PLANNERS, PlannerConfig, batches

FAMILIES = "the first word names the planner family: python -m mjxrl.plan panda|grid [key=value ...]"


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
    map: Path = cli.required("FILE")  # an ASCII .txt map or a ROS map_server .yaml
    start: str | None = None  # r,c (row 0 on top); default: the map's S mark
    goal: str | None = None  # r,c; default: the map's G mark
    cell: float = 0.25  # m per planning cell (ROS maps are resampled to it)

    def __post_init__(self):
        for key in ("start", "goal"):
            if getattr(self, key) is not None:
                cli.parse_cell(getattr(self, key), key)
        if self.cell <= 0:
            raise ValueError(f"cell must be > 0, got {self.cell}")


def grid(args: GridArgs, cfg: grid_vi.GridConfig) -> dict:
    """Value iteration on `args.map`: a line on stdout (stderr where the goal cannot be reached), the record."""
    m = planning.load_map(args.map, args.cell)
    cell = lambda text, key: None if text is None else cli.parse_cell(text, key)  # noqa: E731
    h, w = m.occupied.shape
    if h * w >= planning.LARGE_GRID:  # seconds of work: say so while it runs
        print(f"value iteration on {h} x {w} cells ...", file=sys.stderr, flush=True)
    record = cli.interruptible(planning.grid, m, cell(args.start, "start"), cell(args.goal, "goal"), cfg)
    timing = f"{record['iterations']} iterations in {record['solve_ms']:.2f} ms (compile {record['compile_ms']:.0f} ms)"
    (r0, c0), (r1, c1) = record["start"], record["goal"]
    if record["reached"]:
        print(
            f"grid {h} x {w}: reached the goal in {len(record['primitives'])} primitives, "
            f"cost {record['cost']:.3f}; {timing}"
        )
    else:
        print(
            f"no path: the goal {r1},{c1} cannot be reached from {r0},{c0} on this {h} x {w} map (walls or "
            f"occupied cells close it off); {timing}",
            file=sys.stderr,
        )
    return record


def panda(args: PandaArgs, cfg: PlannerConfig) -> dict:
    """A batch of Panda problems solved by each planner of `args.planner`: the cost said first, progress
    on stderr, a line per planner on stdout, the record (with `args.out`, the problems, paths and
    per-problem figures in that file; the record printed holds the summaries alone)."""
    if args.problems:
        problems = planning.load_problems(args.problems, cfg, args.seed)
    else:
        problems = planning.panda_problems(args.env, args.n, args.seed, cfg)
    n = problems.start.shape[0]
    rates = Rates()
    said, each = rates.forecast(planning.stages(problems, args.planner))
    budget = batches.budget_bytes(args.memory_gb) / batches.GIB
    print(
        f"planning {n} problems with {', '.join(args.planner)}: {said}; "
        f"calls of at most {budget:.1f} GB (memory_gb) ...",
        file=sys.stderr,
    )
    progress = Progress(each)
    try:
        record = cli.interruptible(planning.solve, problems, args.planner, cfg, args.seed, args.memory_gb, progress)
    finally:
        progress.close()
    rates.record(progress.finished)
    for name, r in record["planners"].items():
        jd = f"{r['median_jd']:.3f}" if r["median_jd"] is not None else "-"
        print(
            f"{name:>8}: success {r['success_rate']:.3f}  {r['ms_per_problem']:.2f} ms/problem  "
            f"{r['problems_per_second']:.0f} problems/s  median JD {jd} rad  (compile "
            f"{r['compile_seconds']:.1f} s; {r['calls']} call(s) of {r['batch']}, {r['call_gb']:.2f} GB each)"
        )
    per_problem = record.pop("results")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        body = {**record, "problems": planning.problems_json(problems), "results": per_problem}
        args.out.write_text(json.dumps(body) + "\n")
    return record


def _main(argv: list[str]) -> int:
    runtime.configure()
    if not argv or argv[0] not in ("panda", "grid"):
        raise cli.UsageError(FAMILIES)
    if argv[0] == "grid":
        args, sections = cli.parse(GridArgs, argv[1:], {"grid": grid_vi.GridConfig()})
        record = grid(args, sections["grid"])
    else:
        args, sections = cli.parse(PandaArgs, argv[1:], {"planner": PlannerConfig()})
        if args.out is not None:
            cli.writable(args.out, "out")
        record = panda(args, sections["planner"])
    print(json.dumps(record))
    return 1 if record.get("reached") is False else 0


def usage() -> str:
    return "\n\n".join(
        [
            cli.help_text(__doc__, None),
            cli.help_text("python -m mjxrl.plan panda [key=value ...]", PandaArgs, {"planner": PlannerConfig()}),
            cli.help_text("python -m mjxrl.plan grid [key=value ...]", GridArgs, {"grid": grid_vi.GridConfig()}),
        ]
    )


def main(argv: list[str] | None = None) -> int:
    return cli.main(_main, usage, argv)


if __name__ == "__main__":
    sys.exit(cli.own_process(main))
