"""The one training driver: `train(cfgs)` takes run configs through check, build, restore, training in
chunks, checkpoints and the final evaluation, for `python -m mjxrl.train` (one cell), `train -m` and
`reproduce` (many) alike.

The cells are grouped into compiled programs (`mjxrl.program.plan`), each trained in chunks of
`learner.chunk_iterations`; between chunks only, every cell gets its row of `metrics.csv` and
TensorBoard, the progress line moves, and every `checkpoint_every` chunks (and the last) each cell's
part of the state is saved by its own checkpointer. A cell writes the run directory a run alone
writes (`mjxrl.runs`), so every other command reads it as if it had run alone, and it ends as that run
alone ends (to float32 rounding; tests/test_sweeps.py).

`deadline` (a `time.time()`) stops at the first chunk boundary after it (one chunk at least), every cell
saved; called again with the same cells (`resume=true`) it continues each from its checkpoints. A cell
whose losses turn non-finite is marked `diverged` and trains on beside the others (its lane of the
program cannot touch theirs).
"""

import dataclasses
import datetime
import json
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import yaml
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn

from mjxrl import config, curves, distributed, report, runs
from mjxrl.checkpoint import Checkpointer
from mjxrl.errors import Interrupted, UsageError, interruptible
from mjxrl.logger import RunLogger
from mjxrl.program import Program, plan


def clock(seconds: float) -> str:
    if not np.isfinite(seconds):
        return "-:--:--"
    return str(datetime.timedelta(seconds=int(round(seconds))))


class Display:
    """Progress of training: a bar on a terminal, one plain line per chunk elsewhere (CI logs, files).

    It says what the program is doing (compiling, training, evaluating), the rate and the time left
    from the measured rate of training (compilation apart), in at most 80 columns.
    """

    def __init__(self, total_steps: int, start_steps: int = 0, console: Console | None = None):
        self.console = console or Console(stderr=True)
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
    return int(np.asarray(distributed.fetch(state.env_steps)).reshape(-1)[0])


def row(metrics: dict, seeds: int) -> dict:
    """Chunk metrics as CSV columns: as they are for one seed; mean, std and per seed for several.

    Episode metrics are means over the episodes that ended in the chunk, NaN where none did."""
    metrics = distributed.fetch(metrics)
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


def _diverged(metrics: dict) -> bool:
    losses = [np.asarray(v) for k, v in metrics.items() if k != "episode" and "loss" in k]
    return any(not np.all(np.isfinite(v)) for v in losses)


def _start(program: Program, checkpointers: list[Checkpointer], console: Console):
    """(state, env steps it holds, wall time it had taken): every cell restored at the newest step all
    of them hold, or all fresh."""
    cfgs = program.cfgs
    held = [set(c.steps()) for c in checkpointers]
    if all(cfg.run.resume for cfg in cfgs) and all(held) and (common := set.intersection(*held)):
        template, parts, wall = program.template(), [], 0.0
        for cfg, ck in zip(cfgs, checkpointers, strict=True):
            restored = ck.restore(template, at_most=max(common))
            if restored is None:
                raise UsageError(f"no checkpoint in {ck.directory} could be read back (see the warnings above)")
            state, meta, step = restored
            runs.check_resumable(meta["config"], cfg, program.learner.resumable)
            parts.append((state, step))
            wall = max(wall, float(meta.get("wall_time", 0.0)))
        steps = {s for _, s in parts}
        if len(steps) == 1:
            step = steps.pop()
            what = "the checkpoint" if len(cfgs) == 1 else f"{len(cfgs)} cells' checkpoints"
            console.print(f"resumed from {what} at {step:,} env steps", highlight=False)
            return program.place(program.join([s for s, _ in parts])), step, wall
    what = "" if len(cfgs) == 1 else f" {len(cfgs)} cells"
    console.print(f"initialising{what} (compiling the reset and the chunk) ...", highlight=False)
    learner = program.learner
    return interruptible(program.prepare, min(learner.chunk_iterations, learner.iterations)), None, 0.0


@dataclasses.dataclass
class _Training:
    """One program's training in the steps `train_program` takes: start (restore or prepare, the run
    files begun), chunks until done (each logged, checkpointed, checked against the stop rules),
    finish (the final evaluation, each cell's outcome)."""

    program: Program
    console: Console
    deadline: float
    where: list = dataclasses.field(default_factory=list)
    checkpointers: list = dataclasses.field(default_factory=list)
    loggers: list = dataclasses.field(default_factory=list)
    state: Any = None
    kept: Any = None  # the latest state whose chunk is in every cell's metrics.csv (what an interrupt saves)
    offset: float = 0.0  # wall seconds of the run before this call (a resumed run's)
    setup: float = 0.0
    compile_time: float = 0.0
    train_time: float = 0.0
    trained: int = 0  # env steps trained by this call
    chunk: int = 0
    held: int = 0  # chunks in a row at stop_success
    stopped: bool = False  # at the deadline
    early: bool = False  # at stop_success
    diverged: list = dataclasses.field(default_factory=list)
    display: Any = None

    @property
    def wall(self) -> float:
        return round(self.offset + self.setup + self.compile_time + self.train_time, 3)

    def start(self) -> None:
        tick = time.perf_counter()
        program, cfgs = self.program, self.program.cfgs
        writer = distributed.primary()  # over several processes, process 0 writes the run's files
        self.where = [runs.RunDir(c.run_dir) for c in cfgs]
        program.check()
        self.checkpointers = [
            Checkpointer(w.checkpoints, keep=c.run.keep_checkpoints) for c, w in zip(cfgs, self.where, strict=True)
        ]
        self.state, resumed, self.offset = _start(program, self.checkpointers, self.console)
        self.kept = self.state
        self.setup = time.perf_counter() - tick
        for cfg, w in zip(cfgs, self.where, strict=True):
            w.path.mkdir(parents=True, exist_ok=True)
            if writer:
                w.config.write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
        self.loggers = [
            RunLogger(w.metrics, w.tensorboard, resume_from=resumed) if writer else _Unlogged() for w in self.where
        ]
        total, seeds = program.learner.total_steps, f" x {program.seeds} seeds" if program.seeds > 1 else ""
        if len(cfgs) == 1:
            what = f"{total:,} env steps{seeds} -> {self.where[0].path}"
        else:
            differ = ", ".join(["seed", *program.varying])
            what = f"{len(cfgs)} cells{seeds} x {total:,} env steps (cells differ in {differ})"
        envs = ", ".join(dict.fromkeys(c.env_name for c in cfgs))
        self.console.print(f"[bold]{cfgs[0].algo_name}[/] on [bold]{envs}[/]: {what}", highlight=False)
        self.display = Display(total, env_steps(self.state), self.console)
        self.diverged = [False] * len(cfgs)

    def step(self, done: int) -> bool:
        """One chunk from `done` iterations: trained, logged, saved where due; whether training goes on."""
        program, learner, first = self.program, self.program.learner, self.program.cfgs[0]
        iterations = min(learner.chunk_iterations, learner.iterations - done)
        if not program.compiled(iterations):
            self.display.stage("compiling")
        self.compile_time += interruptible(program.compile, self.state, iterations)
        self.display.stage("training")
        clock_start = time.perf_counter()
        self.state, metrics = interruptible(program.train, self.state, iterations)  # Ctrl-C keeps the last chunk
        metrics = distributed.fetch(metrics)
        elapsed = time.perf_counter() - clock_start
        self.train_time += elapsed
        self.chunk += 1
        self.trained += iterations * learner.steps_per_iteration
        steps, wall = env_steps(self.state), self.wall
        rate = iterations * learner.steps_per_iteration * program.seeds / elapsed
        mean = _log(
            program, self.loggers, metrics, self.diverged, env_steps=steps, wall_time=wall, steps_per_second=rate
        )
        self.kept = self.state
        eta = (learner.total_steps - steps) * self.train_time / max(self.trained, 1)
        self.display.update({"env_steps": steps, "steps_per_second": rate * len(program.cfgs), **mean}, eta)
        last = done + iterations == learner.iterations
        self.held = self.held + 1 if _holds(first.run.stop_success, mean, learner.num_envs) else 0
        self.early = not last and self.held >= first.run.stop_chunks
        last |= self.early
        if self.chunk % first.run.checkpoint_every == 0 or last or time.time() >= self.deadline:
            _save(program, self.checkpointers, self.state, steps, wall)
        if self.early:
            self.console.print(
                f"stop_success: the training success held >= {first.run.stop_success:g} for "
                f"{self.held} chunks; stopping at {steps:,} env steps",
                highlight=False,
            )
            return False
        if time.time() >= self.deadline and not last:
            self.stopped = True
            return False
        return True

    def chunks(self) -> None:
        learner = self.program.learner
        try:
            while (done := learner.iterations_done(env_steps(self.state))) < learner.iterations:
                if not self.step(done):
                    break
            if not self.stopped:
                self.display.stage("evaluating")
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the last whole chunk logged is kept
            steps = env_steps(self.kept)
            if steps not in self.checkpointers[0].steps():
                _save(self.program, self.checkpointers, self.kept, steps, self.wall)
            cfgs = self.program.cfgs
            where_to = self.where[0].path if len(cfgs) == 1 else f"{len(cfgs)} cells' directories"
            raise Interrupted(f"saved at {steps:,} env steps in {where_to}") from None
        finally:
            self.display.close()

    def finish(self) -> list[dict]:
        program, first = self.program, self.program.cfgs[0]
        steps = env_steps(self.state)
        eval_tick = time.perf_counter()
        if self.stopped:
            self.console.print(
                f"stopped at the time limit after {steps:,} env steps; the same command continues", highlight=False
            )
            results = [None] * len(program.cfgs)
        else:
            cells = "" if len(program.cfgs) == 1 else f" of each of {len(program.cfgs)} cells"
            self.console.print(
                f"evaluating the policy{cells} on {first.run.eval_episodes} episodes ...", highlight=False
            )
            results = interruptible(program.final_evaluation, self.state)
        seconds = {
            "setup": self.setup,
            "compile": self.compile_time,
            "train": self.train_time,
            "evaluation": time.perf_counter() - eval_tick,
        }
        return _outcomes(program, self.where, results, self.diverged, self.stopped, steps, seconds, self.early)


def train_program(program: Program, deadline: float = float("inf"), console: Console | None = None) -> list[dict]:
    """Train the cells of one program into their run directories (see the module's docstring).

    Returns per cell {"run_dir", "status" (finished | stopped | diverged), "env_steps", "result"
    (the train_eval.json content, None when stopped), "setup_seconds", "compile_seconds", "train_seconds",
    "evaluation_seconds"}."""
    training = _Training(program, console or distributed.console(), deadline)
    try:
        training.start()
        training.chunks()
    finally:
        for x in (*training.loggers, *training.checkpointers):
            x.close()
    return training.finish()


class _Unlogged:
    """The logger of a process that writes no files (not the first of a distributed run)."""

    def log(self, row: dict) -> None:
        pass

    def close(self) -> None:
        pass


def _holds(threshold: float | None, mean: dict, num_envs: int) -> bool:
    """Whether a chunk's training success (its lowest lane's, `mean`'s `success_rate_min`) meets `threshold`,
    over at least `num_envs` episodes in each cell: before every env has run out its horizon once, the
    few episodes that end are the successes (a chunk of random actions with one early success)."""
    value, episodes = mean.get("success_rate_min", np.nan), mean.get("episodes_min", np.nan)
    enough = bool(np.isfinite(episodes)) and episodes >= num_envs
    return threshold is not None and bool(np.isfinite(value)) and value >= threshold and enough


def _save(program: Program, checkpointers: list[Checkpointer], state, steps: int, wall: float) -> None:
    for i, cfg in enumerate(program.cfgs):
        meta = {"env_steps": steps, "wall_time": wall, "config": cfg.to_dict()}
        checkpointers[i].save(steps, program.cell(state, i), meta)


def _log(program: Program, loggers: list[RunLogger], metrics: dict, diverged: list[bool], **head) -> dict:
    """Each cell's row of a chunk logged (`head` first: env steps, wall time, rate), its divergence
    noted; the means over the cells of their return and success (for the progress line)."""
    rows = []
    for i, logger in enumerate(loggers):
        m = program.cell(metrics, i)
        diverged[i] |= _diverged(m)
        rows.append({**head, **row(m, program.seeds)})
        logger.log(rows[-1])
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # no cell ended an episode: NaN
        keys = [k for k in ("return", "success_rate") if k in rows[0]]
        mean = {k: float(np.nanmean([r[k] for r in rows])) for k in keys}
        if "success_rate" in rows[0]:  # every lane's own (a cell of several seeds: each seed's)
            lanes = [v for r in rows for k, v in r.items() if k.startswith("success_rate_seed")]
            lanes = lanes or [r["success_rate"] for r in rows]
            mean["success_rate_min"] = float(np.min(lanes)) if np.all(np.isfinite(lanes)) else float("nan")
            mean["episodes_min"] = float(np.min([r.get("episodes", np.nan) for r in rows]))
        return mean


def _outcomes(program: Program, where, results, diverged, stopped: bool, steps: int, seconds: dict, early: bool):
    """Each cell's train_eval.json, curves and report written (where it finished); its outcome. `early`:
    the run met `stop_success` before its last step (`stopped_early` in train_eval.json)."""
    out = []
    for i, w in enumerate(where):
        result = results[i]
        if result is not None and distributed.primary():
            result.update(
                env_steps=steps,
                train_seconds=round(seconds["train"], 2),
                setup_seconds=round(seconds["setup"] + seconds["compile"], 2),
                cells_in_program=len(program),
                diverged=diverged[i],
                stopped_early=early,
            )
            w.train_eval.write_text(json.dumps(result, indent=2) + "\n")
            curves.learning_curves([w.path], w.curves, [w.path.name])
            report.write(w.path)
        status = "diverged" if diverged[i] else ("stopped" if stopped else "finished")
        outcome = {"run_dir": str(w.path), "status": status, "env_steps": steps, "result": result}
        out.append(outcome | {f"{k}_seconds": round(v, 2) for k, v in seconds.items()})
    return out


def _may_start(deadline: float, now: float, out: list[dict | None]) -> bool:
    """Whether a program after the first starts: no program stopped, and the deadline is at least the
    longest setup and compilation seen so far away (a program that starts later reaches its first
    checkpoint past the deadline by more than a chunk, where a caller's hard limit kills it unsaved)."""
    done = [o for o in out if o is not None]
    if any(o["status"] == "stopped" for o in done):
        return False
    needed = max((o.get("setup_seconds", 0.0) + o.get("compile_seconds", 0.0) for o in done), default=0.0)
    return deadline - now > needed


def build(cfgs: list[config.Config]) -> list[tuple[list[int], Program]]:
    """The programs of `cfgs` (`plan`), each built once (its env and learner): (indices, program)."""
    return [(index, Program([cfgs[i] for i in index])) for index in plan(cfgs)]


def train(
    cfgs: list[config.Config],
    deadline: float = float("inf"),
    console: Console | None = None,
    after: Callable[[list[int], list[dict]], None] | None = None,
    programs: list[tuple[list[int], Program]] | None = None,
    start_missing: bool = False,
) -> list[dict]:
    """Train every cell of `cfgs`: every directory and resumed configuration checked first, then
    program after program (`train_program`; `programs`, `build(cfgs)` by default),
    `after(indices, outcomes)` called after each; the per-cell outcomes in the order of `cfgs`.
    Programs left when `deadline` is nearer than the longest setup and compilation seen (`_may_start`;
    the first program runs one chunk at least) or after a program stopped are not started, their
    cells "pending". `start_missing`: a cell of `resume=true` whose directory does not
    exist yet starts there (a table's cells; a user's `resume=true` there is a mistyped directory)."""
    console = console or distributed.console()
    for cfg in cfgs:
        runs.check_start(cfg, start_missing)
    programs = build(cfgs) if programs is None else programs
    for _, p in programs:
        for cfg in p.cfgs:
            runs.check_saved_config(cfg, p.learner.resumable)
    distributed.barrier("mjxrl: the run directories checked")  # before any process writes one
    out: list[dict | None] = [None] * len(cfgs)
    for n, (index, p) in enumerate(programs):
        if n and not _may_start(deadline, time.time(), out):
            break
        if len(programs) > 1:
            first = p.cfgs[0]
            envs = ", ".join(dict.fromkeys(c.env_name for c in p.cfgs))
            console.print(f"[program {n + 1}/{len(programs)}] {first.algo_name} on {envs}: {len(p)} cell(s)")
        outcomes = train_program(p, deadline, console)
        for i, outcome in zip(index, outcomes, strict=True):
            out[i] = outcome
        if after is not None:
            after(index, outcomes)
    return [o or {"run_dir": str(c.run_dir), "status": "pending"} for o, c in zip(out, cfgs, strict=True)]
