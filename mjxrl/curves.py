"""Learning curves of runs: `metrics.csv` read back, and the figure of return and success against
environment steps and wall time (a band of one standard deviation over seeds for a `seeds=K` run).

Drawn by `python -m mjxrl.train` into every run's `learning_curves.png` and by `python -m mjxrl.plot`;
`navigation` draws a navigation run from above.
"""

import csv
import warnings
from pathlib import Path

import matplotlib
import numpy as np

from mjxrl.errors import UsageError
from mjxrl.runs import RunDir
from planners import maps

matplotlib.use("Agg")  # files only; no display is needed or opened

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402


def _steps(value: float, _position=None) -> str:
    """An env-step tick: 150k, 1.5M (full numbers ran into each other under a panel)."""
    for size, unit in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(value) >= size:
            return f"{value / size:g}{unit}"
    return f"{value:g}"


STEPS = FuncFormatter(_steps)


def read_metrics(run_dir: Path) -> dict[str, np.ndarray]:
    path = RunDir(run_dir).metrics
    if not path.is_file():
        raise UsageError(f"{run_dir} holds no metrics.csv; pass directories written by python -m mjxrl.train")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise UsageError(f"{path} has no rows yet")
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
                if x_key == "env_steps":
                    ax.xaxis.set_major_formatter(STEPS)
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
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # a chunk where no episode ended: NaN, not drawn
                mean, std = np.nanmean(y, 0), np.nanstd(y, 0)
            (line,) = ax.plot(x, mean, label=f"{label} ({len(series)})")
            ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.2, lw=0)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("environment steps")
        ax.xaxis.set_major_formatter(STEPS)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel(key.replace("_", " "))
    title = f"{key.replace('_', ' ')} during training: mean over seeds (count), band one standard deviation"
    return _save(fig, title, out)


def driven_poses(run: dict) -> np.ndarray:
    """The poses [T, 3] a run drove through: up to the first one in an occupied cell, where it had one."""
    poses = np.array(run["poses"])
    return poses if run.get("collision_at") is None else poses[: run["collision_at"] + 1]


def navigation(m: maps.Map, run: dict, path: Path) -> None:
    """A top-down view of one navigation run (`mjxrl.navigation`): walls, the hidden obstacles, the path
    taken, start and goal."""
    h, w = m.occupied.shape
    fig, ax = plt.subplots(figsize=(max(4, w * 0.4), max(3, h * 0.4)))
    extent = (m.origin[0], m.origin[0] + w * m.cell, m.origin[1], m.origin[1] + h * m.cell)
    ax.imshow(m.occupied, cmap="Greys", vmin=0, vmax=1.4, extent=extent, origin="upper")
    for r, c in run["hidden"]:
        x, y = maps.cell_center(m, (r, c))
        ax.add_patch(plt.Rectangle((x - m.cell / 2, y - m.cell / 2), m.cell, m.cell, color="tab:red", alpha=0.7))
    hit = run.get("collision_at")
    driven = driven_poses(run)
    ax.plot(driven[:, 0], driven[:, 1], "-", color="tab:blue", lw=1.5, label="base")
    ends = np.array([maps.cell_center(m, tuple(c)) for c in run["cells"]])
    ax.plot(ends[:, 0], ends[:, 1], "x", color="goldenrod", ms=8, mew=2, label="after each primitive")
    last = driven[-1]
    ending = {"success": "reached the goal", "collision": "collision here", "stuck": "stuck: no valid primitive"}
    ax.plot(
        last[0],
        last[1],
        "X",
        color="black" if hit is None else "tab:red",
        ms=12,
        mew=1.5,
        label=f"end: {ending.get(run['outcome'], 'out of primitives')}",
    )
    sx, sy = maps.cell_center(m, tuple(run["start"]))
    gx, gy = maps.cell_center(m, tuple(run["goal"]))
    ax.plot(sx, sy, "o", color="tab:green", ms=10, label="start")
    ax.plot(gx, gy, "*", color="tab:red", ms=14, label="goal")
    ax.set_xticks(np.arange(extent[0], extent[1] + 1e-9, m.cell), minor=True)
    ax.set_yticks(np.arange(extent[2], extent[3] + 1e-9, m.cell), minor=True)
    ax.grid(which="minor", color="0.85", lw=0.5)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    ax.set_title(
        f"{run['outcome']}: {len(run['primitives'])} primitives, {run['replans']} replans, "
        f"final error {run['final_error_m'] * 100:.1f} cm",
        fontsize=9,
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
