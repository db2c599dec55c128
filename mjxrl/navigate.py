"""Hierarchical navigation of the omni base: `python -m mjxrl.navigate map=FILE [key=value ...]`.

    python -m mjxrl.navigate map=envs/omni/maps/lab.txt start=0,17 goal=8,0 obstacles=2 plot=true video=true

Value iteration on the grid map picks each primitive, the learned primitive policy (`variant`) drives
the base there in MJX, hidden obstacles are revealed within `sensing` and trigger a warm-started replan;
the base's disc footprint is checked against the true map at every control step (`mjxrl.navigation`
says how). `n` runs go in lockstep. Writes `out/navigation.json` (and with plot=true, video=true a PNG
and a GIF of run 0).
"""

import json
import sys

from mjxrl import cli, navigation, runtime
from mjxrl.navigation import NavigateArgs
from planners import grid_vi


def _main(argv: list[str]) -> int:
    runtime.configure()
    args, sections = cli.parse(NavigateArgs, argv, {"grid": grid_vi.GridConfig()})
    cli.writable(args.out, "out", directory=True)
    result = cli.interruptible(navigation.run, args, sections["grid"], lambda line: print(line, file=sys.stderr))
    tg, placed = result["time_to_goal_s"], result["obstacles_placed"]
    hidden = ""
    if args.obstacles and min(placed) < args.obstacles:  # a run's first path too short for the count asked
        hidden = f", hidden obstacles {min(placed)}-{max(placed)} a run ({args.obstacles} asked, where they fit)"
    print(
        f"navigation: success {result['success_rate']:.3f} over {args.n} runs {result['outcomes']}, "
        f"time to goal {tg if tg is None else round(tg, 1)} s, replans {result['replans_per_run']:.2f} a run"
        f"{hidden} -> {args.out / 'navigation.json'}"
    )
    print(json.dumps({k: v for k, v in result.items() if k != "per_run"}))
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.main(_main, lambda: cli.help_text(__doc__, NavigateArgs, {"grid": grid_vi.GridConfig()}), argv)


if __name__ == "__main__":
    sys.exit(cli.own_process(main))
