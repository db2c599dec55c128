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

import json
import sys

from mjxrl import cli, planning, runtime
from mjxrl.planning import GridArgs, PandaArgs
from planners import grid_vi
from planners.sampling import PlannerConfig

FAMILIES = "the first word names the planner family: python -m mjxrl.plan panda|grid [key=value ...]"


def _main(argv: list[str]) -> int:
    runtime.configure()
    if not argv or argv[0] not in ("panda", "grid"):
        raise cli.UsageError(FAMILIES)
    if argv[0] == "grid":
        args, sections = cli.parse(GridArgs, argv[1:], {"grid": grid_vi.GridConfig()})
        record = cli.interruptible(planning.grid, args, sections["grid"])
    else:
        args, sections = cli.parse(PandaArgs, argv[1:], {"planner": PlannerConfig()})
        if args.out is not None:
            cli.writable(args.out, "out")
        record = planning.panda(args, sections["planner"])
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
