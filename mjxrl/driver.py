"""What the training loops of a run (`mjxrl.train`) and of a sweep's groups (`mjxrl.sweeps`) share:
the progress display, a chunk's CSV row, the summary of evaluation episodes."""

import datetime
import time

import jax
import numpy as np
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn


def random_policy(env):
    def policy(obs, key):
        return jax.random.uniform(key, (obs.shape[0], env.action_size), minval=-1.0, maxval=1.0)

    return policy


def summary(final: dict) -> dict:
    """Means of an evaluation's per-episode metrics (`success_rate` for success)."""
    final = jax.device_get(final)
    out = {"episodes": int(final["return"].shape[0]), "mean_return": float(np.mean(final["return"]))}
    success = final["success"] > 0 if "success" in final else None
    if success is not None:
        out["success_rate"] = float(np.mean(success))
    for k, v in final.items():
        if k in ("return", "success"):
            continue
        out[f"mean_{k}"] = float(np.mean(v))
        if success is not None:
            out[f"mean_{k}_success"] = float(np.mean(v[success])) if success.any() else None
    return out


def clock(seconds: float) -> str:
    if not np.isfinite(seconds):
        return "-:--:--"
    return str(datetime.timedelta(seconds=int(round(seconds))))


class Display:
    """Progress of a run: a bar on a terminal, one plain line per chunk elsewhere (CI logs, files).

    It says what the run is doing (compiling, training, evaluating), the rate and the time left from
    the measured rate of training (compilation apart), in at most 80 columns.
    """

    def __init__(self, total_steps: int, start_steps: int = 0):
        self.console = Console(stderr=True)
        self.total, self.progress, self.current = total_steps, None, None
        if self.console.is_terminal:
            self.progress = Progress(
                TextColumn("{task.description:<9}"),
                BarColumn(bar_width=16),
                TextColumn("{task.fields[line]}"),
                console=self.console,
                transient=False,
            )
            self.task = self.progress.add_task("compiling", total=total_steps, completed=start_steps, line="")
            self.progress.start()

    def stage(self, name: str) -> None:
        if name == self.current:
            return
        self.current = name
        if self.progress is not None:
            self.progress.update(self.task, description=name)
        else:
            self.console.print(f"{name} ...", highlight=False)

    def update(self, row: dict, eta_seconds: float) -> None:
        ret, success = row.get("return", np.nan), row.get("success_rate", np.nan)
        score = f"ret {ret:.2f}" if np.isfinite(ret) else "ret -"
        if "success_rate" in row:
            score += f" succ {success:.2f}" if np.isfinite(success) else " succ -"
        steps = (
            f"{row['env_steps'] / 1e3:,.0f}k/{self.total / 1e3:,.0f}k"
            if self.total >= 1e4
            else (f"{row['env_steps']:,}/{self.total:,}")
        )
        line = f"{steps} {row['steps_per_second']:,.0f}/s {score} ETA {clock(eta_seconds)}"
        if self.progress is not None:
            self.progress.update(self.task, completed=row["env_steps"], description="training", line=line)
        else:
            self.console.print(f"steps {line}", highlight=False)

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()


def env_steps(state) -> int:
    return int(np.asarray(jax.device_get(state.env_steps)).reshape(-1)[0])


def row(metrics: dict, seeds: int) -> dict:
    """Chunk metrics as CSV columns: as they are for one seed; mean, std and per seed for several.

    Episode metrics are means over the episodes that ended in the chunk, NaN where none did."""
    metrics = jax.device_get(metrics)
    flat = {k: np.asarray(v, np.float64) for k, v in metrics.items() if k != "episode"}
    for k, v in metrics["episode"].items():
        flat["success_rate" if k == "success" else k] = np.asarray(v, np.float64)
    if seeds == 1:
        return {k: float(v) for k, v in flat.items()}
    with np.errstate(all="ignore"):
        row = {k: float(np.nanmean(v)) if np.isfinite(v).any() else float("nan") for k, v in flat.items()}
        for k in ("success_rate", "return"):
            if k in flat:
                row[f"{k}_std"] = float(np.nanstd(flat[k])) if np.isfinite(flat[k]).any() else float("nan")
                row.update({f"{k}_seed{i}": float(x) for i, x in enumerate(flat[k])})
    return row


def chunk(program, state, iterations: int, display: "Display"):
    """One training chunk of `program` (a `runs.Program` or a `sweeps.Group`), compiled first if need be:
    (state, metrics on the host, compile seconds, training seconds)."""
    if not program.compiled(iterations):
        display.stage("compiling")
    compile_s = program.compile(state, iterations)
    display.stage("training")
    tick = time.perf_counter()
    state, metrics = program.train(state, iterations)
    metrics = jax.device_get(metrics)
    return state, metrics, compile_s, time.perf_counter() - tick
