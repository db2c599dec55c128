"""Learning curves: `python -m mjxrl.plot runs=DIR[,DIR...] [out=FILE] [labels=a,b,...]`.

Each run directory's `metrics.csv` (one row a training chunk) gives the mean return and success rate
of the episodes that ended in the chunk, against environment steps and against wall time (setup
and compilation included). A run trained with `seeds=K` has the mean over its seeds as the line and
the mean plus/minus one standard deviation over them as the band, like the thesis' Figures 5.1-5.6.
Several directories are compared on one figure, by default `outputs/plots/<run names>.png`; one
directory's figure goes to `DIR/learning_curves.png` (which `python -m mjxrl.train` draws at the end
of every run). A chunk in which no episode ended has no value: the curve shows a gap there.

    python -m mjxrl.plot runs=outputs/sac,outputs/td3 labels=SAC,TD3
"""

import dataclasses
import sys
from pathlib import Path

from mjxrl import cli, curves

FIGURES = (".png", ".pdf", ".svg", ".jpg")  # the kinds of file a figure is written as


@dataclasses.dataclass(frozen=True)
class PlotArgs:
    runs: tuple[str, ...] = cli.required("DIR[,DIR...]")  # run directories written by python -m mjxrl.train
    out: Path | None = None  # the PNG (default: DIR/learning_curves.png for one run, else outputs/plots/...)
    labels: tuple[str, ...] = ()  # one per run (default: the directories' names)

    def __post_init__(self):
        if not self.runs:
            raise ValueError("runs=DIR[,DIR...] names at least one run directory")
        if self.labels and len(self.labels) != len(self.runs):
            raise ValueError(f"labels names {len(self.labels)} runs, runs names {len(self.runs)}")
        if self.out is not None:
            if self.out.is_dir():
                raise ValueError(f"out={self.out} is a directory; name the figure's file (out={self.out}/curves.png)")
            if self.out.suffix.lower() not in FIGURES:
                raise ValueError(f"out must name a {', '.join(FIGURES)} file, got {str(self.out)!r}")
            blocked = next((p for p in self.out.parents if p.exists() and not p.is_dir()), None)
            if blocked is not None:
                raise ValueError(f"out={self.out} lies under {blocked}, which is a file")


def default_out(run_dirs: list[Path]) -> Path:
    if len(run_dirs) == 1:
        return Path(run_dirs[0]) / "learning_curves.png"
    return Path("outputs") / "plots" / ("_vs_".join(Path(d).name for d in run_dirs)[:120] + ".png")


def _main(argv: list[str]) -> int:
    args, _ = cli.parse(PlotArgs, argv)
    dirs = [Path(d) for d in args.runs]
    out = args.out or default_out(dirs)
    cli.writable(out, "out")
    path = curves.learning_curves(dirs, out, list(args.labels) or None)
    print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.main(_main, lambda: cli.help_text(__doc__, PlotArgs), argv)


if __name__ == "__main__":
    sys.exit(cli.own_process(main))
