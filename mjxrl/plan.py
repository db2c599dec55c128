"""Plan with the batched planners: `python -m mjxrl.plan panda|grid [key=value ...]`.

    python -m mjxrl.plan grid map=envs/omni/maps/lab.txt start=0,17 goal=8,0
    python -m mjxrl.plan panda planner=rrtc env=panda_cuboid n=64
    python -m mjxrl.plan panda planner=prm problems=problems.json out=result.json planner.roadmap_nodes=512

Panda: a batch of reach problems solved in one compiled call (in equal batches where one call would need
more than memory_gb; 4 GB on a CPU by default); prints the cost first, progress on stderr, per planner
the success rate, time per problem and median path length, then one JSON object as the last line.
Problems files: see `mjxrl.planning` (`out` files hold their problems in that form).

Grid: value iteration over the omni base's eight primitives (`planners/grid_vi.py`) on an ASCII map
(.txt: '#' occupied, '.' free, optional S and G marks) or a ROS map_server .yaml (PGM or PNG); the last
line is one JSON object: path ([row, col] cells), primitives, cost, iterations, solve_ms, reached. A goal
the start cannot reach exits with status 1 (reached false).
"""

import json
import sys

from mjxrl import cli, planning, runtime
from mjxrl.planning import GridArgs, PandaArgs
from mjxrl.progress import Progress, Rates
from planners import grid_vi
from planners.sampling import PlannerConfig, batches

FAMILIES = "the first word names the planner family: python -m mjxrl.plan panda|grid [key=value ...]"


def grid(args: GridArgs, cfg: grid_vi.GridConfig) -> dict:
    """Value iteration on `args.map`: a line on stdout (stderr where the goal cannot be reached), the record."""
    m = planning.load_map(args.map, args.cell)
    cell = lambda text, key: None if text is None else cli.parse_cell(text, key)  # noqa: E731
    if m.occupied.size >= planning.LARGE_GRID:  # seconds of work: say so while it runs
        print("value iteration on {} x {} cells ...".format(*m.occupied.shape), file=sys.stderr, flush=True)
    record = cli.interruptible(planning.grid, m, cell(args.start, "start"), cell(args.goal, "goal"), cfg)
    print(planning.grid_line(record), file=sys.stdout if record["reached"] else sys.stderr)
    return record


def panda(args: PandaArgs, cfg: PlannerConfig) -> dict:
    """The batch solved by each planner of `args.planner`: the record (with `args.out`, the problems, paths
    and per-problem figures in that file; the record printed holds the summaries alone)."""
    if args.problems:
        problems = planning.load_problems(args.problems, cfg, args.seed)
    else:
        problems = planning.panda_problems(args.env, args.n, args.seed, cfg)
    n, rates = problems.start.shape[0], Rates()
    said, each = rates.forecast(planning.stages(problems, args.planner))
    budget = f"calls of at most {batches.budget_bytes(args.memory_gb) / batches.GIB:.1f} GB (memory_gb)"
    print(f"planning {n} problems with {', '.join(args.planner)}: {said}; {budget} ...", file=sys.stderr)
    with Progress(each) as progress:
        record = cli.interruptible(planning.solve, problems, args.planner, cfg, args.seed, args.memory_gb, progress)
    rates.record(progress.finished)
    print("\n".join(planning.planner_line(name, r) for name, r in record["planners"].items()))
    body = {**record, "problems": planning.problems_json(problems), "results": record.pop("results")}
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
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
    panda = cli.help_text("python -m mjxrl.plan panda [key=value ...]", PandaArgs, {"planner": PlannerConfig()})
    grid = cli.help_text("python -m mjxrl.plan grid [key=value ...]", GridArgs, {"grid": grid_vi.GridConfig()})
    return "\n\n".join([cli.help_text(__doc__, None), panda, grid])


def main(argv: list[str] | None = None) -> int:
    return cli.main(_main, usage, argv)


if __name__ == "__main__":
    sys.exit(cli.own_process(main))
