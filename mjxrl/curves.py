"""Learning curves of runs: `metrics.csv` read back, and the figure of return and success against
environment steps and wall time (a band of one standard deviation over seeds for a `seeds=K` run).

Drawn by `python -m mjxrl.train` into every run's `learning_curves.png` and by `python -m mjxrl.plot`.
"""

import csv
from pathlib import Path

import matplotlib
import numpy as np

from mjxrl import cli
from mjxrl.runs import RunDir

matplotlib.use("Agg")  # files only; no display is needed or opened

import matplotlib.pyplot as plt  # noqa: E402


def read_metrics(run_dir: Path) -> dict[str, np.ndarray]:
    path = RunDir(run_dir).metrics
    if not path.is_file():
        raise cli.UsageError(f"{run_dir} holds no metrics.csv; pass directories written by python -m mjxrl.train")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise cli.UsageError(f"{path} has no rows yet")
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
    return _save(fig, "learning curves (band: one standard deviation over seeds)", out)


def _save(fig, title: str, out: Path) -> Path:
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def seed_bands(groups: dict[str, dict[str, list[Path]]], out: Path, key: str = "success_rate") -> Path:
    """`key` against env steps, a panel per `groups` entry (an env) and in it a line per label: the
    mean over that label's run directories (its seeds) and a band of one standard deviation."""
    n = len(groups)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False, sharey=True)
    for ax, (title, lines) in zip(axes.flat, groups.items(), strict=False):
        for label, dirs in lines.items():
            series = [read_metrics(d) for d in dirs]
            series = [m for m in series if key in m and len(m["env_steps"])]
            if not series:
                continue
            length = min(len(m["env_steps"]) for m in series)
            x = series[0]["env_steps"][:length]
            y = np.stack([m[key][:length] for m in series])
            with np.errstate(all="ignore"):
                mean, std = np.nanmean(y, 0), np.nanstd(y, 0)
            (line,) = ax.plot(x, mean, label=f"{label} ({len(series)})")
            ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.2, lw=0)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel(key.replace("_", " "))
    title = f"{key.replace('_', ' ')} during training: mean over seeds (count), band one standard deviation"
    return _save(fig, title, out)
