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

import csv
import dataclasses
import sys
from pathlib import Path

import matplotlib
import numpy as np

from mjxrl import cli

matplotlib.use("Agg")  # files only; no display is needed or opened

import matplotlib.pyplot as plt  # noqa: E402

PlotError = cli.UsageError  # input the plot cannot use; the message is one line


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


def read_metrics(run_dir: Path) -> dict[str, np.ndarray]:
    path = Path(run_dir) / "metrics.csv"
    if not path.is_file():
        raise PlotError(f"{run_dir} holds no metrics.csv; pass directories written by python -m mjxrl.train")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise PlotError(f"{path} has no rows yet")
    return {k: np.array([float(r[k]) if r.get(k) not in (None, "") else np.nan for r in rows]) for k in rows[0]}


def learning_curves(run_dirs: list[Path], out: Path, labels: list[str] | None = None) -> Path:
    labels = labels or [Path(d).name for d in run_dirs]
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharey="row")
    for run_dir, label in zip(run_dirs, labels, strict=True):
        m = read_metrics(run_dir)
        for row, key, name in ((0, "return", "mean return"), (1, "success_rate", "success rate")):
            if key not in m:
                continue
            mean = m[key]
            std = m.get(f"{key}_std")
            for col, x_key, x_name in ((0, "env_steps", "environment steps"), (1, "wall_time", "wall time (s)")):
                ax = axes[row, col]
                (line,) = ax.plot(m[x_key], mean, label=label)
                if std is not None:
                    ax.fill_between(m[x_key], mean - std, mean + std, color=line.get_color(), alpha=0.2, lw=0)
                ax.set_xlabel(x_name)
                ax.set_ylabel(name)
                ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("learning curves (band: one standard deviation over seeds)", fontsize=10)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def default_out(run_dirs: list[Path]) -> Path:
    if len(run_dirs) == 1:
        return Path(run_dirs[0]) / "learning_curves.png"
    return Path("outputs") / "plots" / ("_vs_".join(Path(d).name for d in run_dirs)[:120] + ".png")


def _main(argv: list[str]) -> int:
    args, _ = cli.parse(PlotArgs, argv)
    dirs = [Path(d) for d in args.runs]
    path = learning_curves(dirs, args.out or default_out(dirs), list(args.labels) or None)
    print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.main(_main, lambda: cli.help_text(__doc__, PlotArgs), argv)


if __name__ == "__main__":
    sys.exit(main())
