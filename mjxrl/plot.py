"""Learning curves: `python -m mjxrl.plot DIR [DIR ...] [out=FILE] [labels=a,b,...]`.

Each run directory's `metrics.csv` (one row a training chunk) gives the mean return and success rate
of the episodes that ended in the chunk, against environment steps and against wall time (setup
and compilation included). A run trained with `seeds=K` has the mean over its seeds as the line and
the mean plus/minus one standard deviation over them as the band, like the thesis' Figures 5.1-5.6.
Several directories are compared on one figure (default `learning_curves.png` in the current
directory); `python -m mjxrl.train` draws each run's own into `DIR/learning_curves.png`.
"""

import csv
import sys
from pathlib import Path

import numpy as np


class PlotError(ValueError):
    """Input the plot cannot use; the message is one line."""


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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or any(a in ("-h", "--help") for a in argv):
        print(__doc__.strip())
        return 0 if argv else 2
    dirs, out, labels = [], Path("learning_curves.png"), None
    try:
        for item in argv:
            key, eq, value = item.partition("=")
            if eq and key == "out":
                out = Path(value)
            elif eq and key == "labels":
                labels = value.split(",")
            elif eq:
                raise PlotError(f"unknown argument '{item}'; allowed: run directories, out=FILE, labels=a,b")
            else:
                dirs.append(Path(item))
        if not dirs:
            raise PlotError("name at least one run directory")
        if labels is not None and len(labels) != len(dirs):
            raise PlotError(f"labels names {len(labels)} runs, {len(dirs)} directories given")
        path = learning_curves(dirs, out, labels)
    except PlotError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
