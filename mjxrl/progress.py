"""Long work in stages (an evaluation's episodes, a planner's problems): what it will cost, said before
it starts, and progress lines that keep moving while one compiled call runs for minutes.

- `Rates`: the sizes (episodes, planning problems) and seconds of each stage in the last runs on this
  kind of device, kept in `~/.cache/mjxrl/rates.json` (`MJXRL_RATES=FILE` to move it), a line (fixed
  seconds, mostly compilation, and seconds a unit) through them; before the first run on a CPU, the
  lines measured on a 2-core CPU (the `priors` a job's stages come with: its protocol's, and
  `PLANNING_PRIORS`). `estimate` adds a job's stages up; `record` keeps a
  finished job's.
- `Progress`: `progress(stage, done, total)` before a stage's first batch (done 0) and after each; while
  a batch is in flight the stage's line is printed again every few seconds, with its seconds so far
  and the time left (from the stage's own batches once one has ended, from `Rates` before); once the
  stage runs past that, the line says so and re-estimates from the whole stage's rate so far (never a
  fixed "about 1 s left").
"""

import json
import os
import threading
import time
from pathlib import Path

import jax
import numpy as np

from mjxrl import distributed

# (fixed seconds, seconds a problem) of each planner on a 2-core CPU, from the default `evaluate` of a
# Panda SAC run (RRT and PRM on 500 problems at the default planner settings; warm: 53 and 383 s) with
# the compilation of a first run added to the fixed part, and `plan panda n=256` for RRT-Connect and
# Lazy PRM. An evaluation protocol declares its own stages' (`envs.base.Protocol.priors`).
PLANNING_PRIORS = {
    "rrt planning": (35.0, 0.11),
    "rrtc planning": (30.0, 0.055),
    "prm planning": (40.0, 0.76),
    "lazyprm planning": (30.0, 0.11),
}
KEPT = 8  # runs of a stage kept for its line
# Kept runs forecast sizes up to REACH times the largest of them. Beyond, a fit through small runs (their
# seconds mostly compilation, the slope noise) once forecast hours for a 10-minute evaluation: their
# fixed seconds are kept and the seconds a unit are the 2-core CPU's (no forecast where there is none).
REACH = 10


def device_kind() -> str:
    return jax.local_devices()[0].device_kind


def _line(
    runs: list[list[float]], prior: tuple[float, float] | None, units: float | None = None
) -> tuple[float, float] | None:
    """(fixed seconds, seconds a unit) through the kept (units, seconds) of a stage: a least-squares line
    over two sizes or more; from one size, the prior's seconds a unit and the rest fixed. For `units`
    beyond REACH times the largest size kept: the runs' least seconds as fixed, the prior's slope."""
    sizes = {u for u, _ in runs}
    if runs and units is not None and units > REACH * max(sizes):
        return (min(t for _, t in runs), prior[1]) if prior else None
    if len(sizes) >= 2:
        u, t = np.array(runs, float).T
        slope, fixed = np.polyfit(u, t, 1)
        if slope > 0 and fixed >= 0:
            return float(fixed), float(slope)
        return 0.0, float(np.sum(t) / np.sum(u))
    if runs:  # one size: the prior's seconds a unit, the rest fixed (without a prior, half of it)
        units, seconds = runs[-1]
        fixed = min(max(seconds - prior[1] * units, 0.0), seconds) if prior else 0.5 * seconds
        return fixed, (seconds - fixed) / units
    return prior


class Rates:
    """The cost of each stage in the last runs on this kind of device (see the module)."""

    def __init__(self, path: Path | None = None):
        default = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "mjxrl" / "rates.json"
        self.path = Path(path or os.environ.get("MJXRL_RATES") or default)

    def _read(self) -> dict:
        try:
            data = json.loads(self.path.read_text())
            return data if isinstance(data, dict) else {}
        except (OSError, ValueError):
            return {}

    def estimate(
        self, stages: list[tuple[str, int]], priors: dict | None = None
    ) -> tuple[float | None, dict[str, float], str]:
        """(seconds in all, or None where a stage has no rate yet; seconds by stage; where the rates
        come from) of `stages` ([(stage, units)]) on this device; on a CPU that has not run a stage
        yet, its line in `priors` ({stage: (fixed seconds, seconds a unit)}, default `PLANNING_PRIORS`)."""
        priors = PLANNING_PRIORS if priors is None else priors
        cpu = jax.local_devices()[0].platform == "cpu"
        measured = self._read().get(device_kind(), {})
        each = {}
        for stage, units in stages:
            runs = [r for r in measured.get(stage, []) if isinstance(r, list) and len(r) == 2 and r[0] > 0]
            line = _line(runs, priors.get(stage) if cpu else None, units)
            if line is not None:
                each[stage] = line[0] + line[1] * units
        seen = any(stage in measured for stage, _ in stages)
        source = "the last runs on this machine" if seen else ("a 2-core CPU's rates" if cpu else "")
        return (sum(each.values()) if len(each) == len(stages) else None), each, source

    def forecast(self, stages: list[tuple[str, int]], priors: dict | None = None) -> tuple[str, dict[str, float]]:
        """(what a command says of its time before it starts, seconds by stage for `Progress`)."""
        total, each, source = self.estimate(stages, priors)
        said = f"about {duration(total)} ({source})" if total is not None else "time not known yet on this device"
        return said, each

    def record(self, stages: dict[str, tuple[int, float]]) -> None:
        """Keep the finished stages ({stage: (units, seconds)}); a file that cannot be written is left
        alone (the estimate is a convenience, never a reason to fail)."""
        if not stages or not distributed.primary():
            return
        data = self._read()
        mine = data.setdefault(device_kind(), {})
        for stage, (units, seconds) in stages.items():
            if units > 0:
                mine[stage] = ([r for r in mine.get(stage, []) if r[0] != units] + [[units, round(seconds, 3)]])[-KEPT:]
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_suffix(".tmp")
            tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
            tmp.replace(self.path)
        except OSError:
            pass


def duration(seconds: float) -> str:
    """`45 s`, `3.5 min`, `1.2 h`."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


class Progress:
    """Progress lines on stderr (process 0's), one a batch and one every `every` seconds while a batch
    runs: `  stage: done/total (seconds so far, about T left)`. `estimates`: seconds a stage is expected
    to take, for the time left before its first batch ends. `finished`: {stage: (units, seconds)}. As a
    context manager it closes at the block's end. `console`: where the lines go (process 0's stderr)."""

    def __init__(self, estimates: dict[str, float] | None = None, every: float = 5.0, console=None):
        self.console = console if console is not None else distributed.console()
        self.estimates, self.every = dict(estimates or {}), every
        self.stage, self.done, self.total, self.first = None, 0, 0, None
        self.tick = self.last = self.printed = time.perf_counter()
        self.finished: dict[str, tuple[int, float]] = {}
        self._lock, self._stop = threading.Lock(), threading.Event()
        self._thread = threading.Thread(target=self._beat, daemon=True)
        self._thread.start()

    def __call__(self, stage: str, done: int, total: int) -> None:
        with self._lock:
            now = time.perf_counter()
            if stage != self.stage:
                self.stage, self.tick, self.first = stage, (now if done == 0 else self.last), None
            elif done > 0 and self.first is None:
                self.first = (now, done)  # the first batch's end: compilation is behind it
            self.done, self.total, self.last = done, total, now
            if done >= total:
                self.finished[stage] = (total, now - self.tick)
            self._print(now)

    def _left(self, now: float) -> float | None:
        """Seconds left by the estimate in force; <= 0 once the stage runs past it; None: no estimate."""
        remaining = self.total - self.done
        if remaining <= 0:
            return 0.0
        if self.first is not None and self.done > self.first[1]:  # from the batches after the first
            return (self.last - self.first[0]) / (self.done - self.first[1]) * remaining - (now - self.last)
        if self.done > 0 and self.stage not in self.estimates:  # the first batch, compilation and all
            return (self.last - self.tick) / self.done * remaining - (now - self.last)
        if self.stage in self.estimates:
            return self.estimates[self.stage] - (now - self.tick)
        return None

    def _said(self, now: float) -> str:
        left = self._left(now)
        if self.done >= self.total:
            return "done"
        if left is None:
            return "time left unknown until its first batch ends"
        if left >= 1.0:
            return f"about {duration(left)} left"
        if self.done > 0:  # past the estimate: the rate of the whole stage so far
            again = (now - self.tick) / self.done * (self.total - self.done)
            return f"longer than estimated; about {duration(max(again, 1.0))} left at its rate so far"
        return "longer than estimated; no batch finished yet to estimate from"

    def _print(self, now: float) -> None:
        said = self._said(now)
        line = f"  {self.stage}: {self.done:,}/{self.total:,} ({duration(now - self.tick)}, {said})"
        self.console.print(line, highlight=False, soft_wrap=True)
        self.printed = now

    def _beat(self) -> None:
        while not self._stop.wait(min(1.0, self.every)):
            with self._lock:
                now = time.perf_counter()
                if self.stage is not None and self.done < self.total and now - self.printed >= self.every:
                    self._print(now)

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
