"""A paper's table reproduced: the library of `python -m mjxrl.reproduce table=NAME [scale=...] [time_limit=S]`.

A table is declared in `mjxrl/paper_tables/<name>.yaml`: its envs, algorithms, seeds, rows (named sets of
overrides, e.g. the paper's settings and ours), the training budgets and the evaluation protocol's
sizes per scale (`protocol:`, the keys `evaluate` takes as `protocol.*`; a scale may narrow the envs,
algorithms and seeds) and the paper whose figures stand beside ours (`mjxrl.papers.CELL_FIGURES`).
Every env x algo x row x seed is a cell with its own run directory,
`runs/<table>/<scale>/<env>/<algo>/<row>/seed<k>`; cells that share array shapes train as one
compiled program (`mjxrl.program`, trained by `mjxrl.driver`). A trained cell is evaluated by its env's protocol
(`mjxrl.evaluation`, its `evaluation.json` in the cell's directory), and after every
evaluated cell `<out>/<table>[_<scale>].json` and `.md` are rewritten (the gpu scale's files carry no
suffix), with a learning-curve figure `<table>[_<scale>]_curves.png` (mean and band over seeds).

`rows=A,B` trains and reports only those rows (their cells keep their run directories, so a table
can be run a row at a time). `time_limit=S` stops at the first chunk boundary after S seconds, every
running cell saved; the same command again continues every cell from its checkpoints and skips the
cells already evaluated. A cell the table's JSON lists as evaluated whose run directory is not on this
machine (the JSON came back from another machine, the run directories did not) keeps its evaluation and
is not trained again, so a table too long for one machine's time is filled over several.
"""

import dataclasses
import functools
import json
import os
import shutil
import time
from collections import Counter
from pathlib import Path

import jax
import numpy as np
import yaml
from rich.console import Console

from mjxrl import cli, config, curves, distributed, driver, evaluation, papers, program, report, runs, runtime
from mjxrl.errors import Interrupted, UsageError, interruptible, required
from mjxrl.progress import Progress
from mjxrl.registry import REPORTS

TABLES = Path(__file__).resolve().parent / "paper_tables"  # package data: a wheel ships them
SCALES = ("gpu", "cpu", "smoke")


def _paper(paper: str | None, cell: "Cell") -> dict:
    """The paper's figures of a cell's (env, algo, row), by the table's `paper` (`mjxrl.papers.CELL_FIGURES`)."""
    figures = papers.CELL_FIGURES.get(paper) if paper is not None else None
    return figures(cell.env, cell.algo, cell.cfg.env) if figures is not None else {}


@dataclasses.dataclass(frozen=True)
class ReproduceArgs:
    table: str = required("NAME")  # a table of mjxrl/paper_tables/ (safety, smoothness, primitives) or a .yaml file
    scale: str = "gpu"  # gpu | cpu | smoke: the budgets and sizes of the table's scale
    time_limit: float | None = None  # seconds; stop after saving at a chunk boundary (run again to go on)
    rows: tuple[str, ...] = ()  # only these rows of the table (comma-separated; none: every row)
    runs: Path = Path("runs")  # root of the cells' run directories
    out: Path = Path("outputs/tables")  # the table's JSON, markdown and figure (benchmarks/results: the shipped)
    overwrite: bool = False  # replace a table JSON in `out` that is not this table's own (a continuation is)
    plan: bool = False  # print the table's programs, env steps and predicted times, and run nothing
    # each program over a mesh of devices; auto: all over several processes, the scale's `host_devices`
    # on one process without a GPU (the CPU split into that many single-threaded devices,
    # `runtime.split_cpu`), else 1
    devices: str = "auto"  # auto | all (every process' too) | a count: each program over a mesh of devices

    def __post_init__(self):
        if self.scale not in SCALES:
            raise ValueError(f"scale must be one of {', '.join(SCALES)}, got {self.scale!r}")
        if self.time_limit is not None and self.time_limit <= 0:
            raise ValueError(f"time_limit must be > 0 seconds, got {self.time_limit}")
        if self.devices not in ("auto", "all") and not (self.devices.isdigit() and int(self.devices) >= 1):
            raise ValueError(f"devices must be auto, all or a positive count, got {self.devices!r}")


@dataclasses.dataclass(frozen=True)
class Cell:
    env: str
    algo: str
    row: str
    seed: int
    cfg: config.Config


def load_table(name: str) -> dict:
    """The table `mjxrl/paper_tables/<name>.yaml`, or the table file `name` (a path ending in .yaml)."""
    path = Path(name) if name.endswith((".yaml", ".yml")) else TABLES / f"{name}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in TABLES.glob("*.yaml")))
        raise UsageError(f"unknown table {name!r}; tables: {known}")
    try:
        table = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise UsageError(f"{path} is not valid YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(table, dict):
        raise UsageError(f"{path}: a table is a mapping of envs, algos, seeds, rows and scales")
    for key in ("envs", "algos", "seeds", "rows", "scales"):
        if key not in table:
            raise UsageError(f"{path}: the table needs a '{key}' entry")
    _check_table(table, path)
    return table


def _words(value) -> bool:
    return isinstance(value, list) and all(isinstance(w, str) for w in value)


def _check_table(table: dict, path: Path) -> None:
    """Each entry of a table file of the type `cells` reads, or one line naming the entry."""

    def need(ok: bool, where: str, what: str, value) -> None:
        if not ok:
            raise UsageError(f"{path}: {where} must be {what}, got {value!r}")

    def names(value, where):
        need(_words(value) and bool(value), where, "a list of names, [a, b, ...]", value)

    def seeds(value, where):
        ok = (
            isinstance(value, list)
            and bool(value)
            and all(isinstance(x, int) and not isinstance(x, bool) for x in value)
        )
        need(ok, where, "a list of integer seeds, [0, 1, ...]", value)

    names(table["envs"], "envs")
    names(table["algos"], "algos")
    seeds(table["seeds"], "seeds")
    rows = table["rows"]
    need(isinstance(rows, dict) and bool(rows), "rows", "a mapping of row names to lists of key=value words", rows)
    for row, words in rows.items():
        need(words is None or _words(words), f"rows.{row}", "a list of key=value words", words)
    need(
        isinstance(table["scales"], dict) and bool(table["scales"]),
        "scales",
        "a mapping of scale names",
        table["scales"],
    )
    for name, scale in table["scales"].items():
        need(isinstance(scale, dict), f"scales.{name}", "a mapping (train, protocol, envs, ...)", scale)
        for key in ("envs", "algos"):
            if key in scale:
                names(scale[key], f"scales.{name}.{key}")
        if "seeds" in scale:
            seeds(scale["seeds"], f"scales.{name}.seeds")
        if "train" in scale:
            need(_words(scale["train"]), f"scales.{name}.train", "a list of key=value words", scale["train"])
        if "rows" in scale:
            ok = _words(scale["rows"]) or isinstance(scale["rows"], dict)
            need(ok, f"scales.{name}.rows", "a list of the table's row names, or a mapping of rows", scale["rows"])
        need("evaluate" not in scale, f"scales.{name}", "without 'evaluate' (now 'protocol')", scale)
        if "host_devices" in scale:
            value = scale["host_devices"]
            ok = isinstance(value, int) and not isinstance(value, bool) and value >= 1
            need(ok, f"scales.{name}.host_devices", "a positive integer (host devices on a CPU)", value)
        if "protocol" in scale:
            need(
                isinstance(scale["protocol"], dict),
                f"scales.{name}.protocol",
                "a mapping of the protocol's keys (n_configs: 100, ...)",
                scale["protocol"],
            )
        per_algo = scale.get("algo_train", {})
        ok = isinstance(per_algo, dict) and all(_words(v) for v in per_algo.values())
        need(ok, f"scales.{name}.algo_train", "a mapping of algorithms to lists of key=value words", per_algo)
        restrictions = (("algo_rows", "algorithms to lists of row names"), ("row_envs", "row names to lists of envs"))
        for key, what in restrictions:
            given = scale.get(key, {})
            ok = isinstance(given, dict) and all(_words(v) for v in given.values())
            need(ok, f"scales.{name}.{key}", f"a mapping of {what}", given)


def host_devices(table: dict, scale: str) -> int:
    """The host devices the table's `scale` runs its programs over on a machine without a GPU (its
    `host_devices`, 1 where it names none or the scale is not the table's)."""
    return int((table["scales"].get(scale) or {}).get("host_devices", 1))


def resolve_devices(table: dict, scale: str, devices: str) -> str:
    """`devices` as the cells' `devices=` setting: "auto" is every device over several processes (what
    such a run must use), the scale's `host_devices` on one process of a machine without a GPU (as many
    as this process has: `runtime.split_cpu` made them), else 1."""
    if devices != "auto":
        return devices
    if jax.process_count() > 1:
        return "all"
    if not runtime.cpu_only():
        return "1"
    return str(max(1, min(host_devices(table, scale), jax.local_device_count())))


def cells(table: dict, name: str, scale: str, root: Path, only: tuple[str, ...] = (), devices: str = "1") -> list[Cell]:
    """Every cell of the table at `scale` (of the rows `only`, when given), each config loaded and
    checked (nothing runs before all are)."""
    if scale not in table["scales"]:
        raise UsageError(f"table {name} has no scale {scale!r}; it has: {', '.join(table['scales'])}")
    s = table["scales"][scale]
    envs, algos, seeds = s.get("envs", table["envs"]), s.get("algos", table["algos"]), s.get("seeds", table["seeds"])
    rows = s.get("rows", table["rows"])
    if isinstance(rows, list):  # a scale that names some of the table's rows
        missing = [r for r in rows if r not in table["rows"]]
        if missing:
            known = ", ".join(table["rows"])
            raise UsageError(f"table {name}, scale {scale}: no row {missing[0]!r}; its rows: {known}")
        rows = {r: table["rows"][r] for r in rows}
    scale_rows = list(rows)
    unknown = [r for r in only if r not in rows]
    if unknown:
        raise UsageError(f"table {name} ({scale}) has no row {unknown[0]!r}; its rows: {', '.join(rows)}")
    rows = {r: v for r, v in rows.items() if not only or r in only}

    def restriction(key: str, keys: list, values: list, what: str) -> dict:  # {key: the values it trains on}
        given = s.get(key, {})
        for k, named in given.items():
            bad = [k] if k not in keys else [v for v in named if v not in values]
            if bad:
                raise UsageError(f"table {name}, scale {scale}: {key} names {bad[0]!r}, not one of its {what}")
        return given

    algo_rows = restriction("algo_rows", algos, scale_rows, "algos or rows")  # an algorithm on some rows only
    row_envs = restriction("row_envs", scale_rows, envs, "rows or envs")  # a row in some envs only
    out = []
    for env in envs:
        for algo in algos:
            named = [r for r in rows if algo not in algo_rows or r in algo_rows[algo]]
            for row in [r for r in named if r not in row_envs or env in row_envs[r]]:
                for seed in seeds:
                    run_dir = Path(root) / name / scale / env / algo / row / f"seed{seed}"
                    per_algo = s.get("algo_train", {}).get(algo, [])
                    overrides = [f"env={env}", f"algo={algo}", "preset=thesis", *s.get("train", []), *per_algo]
                    overrides += rows[row] or []
                    overrides += [f"seed={seed}", "resume=true", f"run_dir={run_dir}", f"devices={devices}"]
                    try:
                        cfg = config.load(overrides)
                    except UsageError as e:
                        raise UsageError(f"table {name}, cell {env}/{algo}/{row}/seed{seed}: {e}") from None
                    out.append(Cell(env, algo, row, seed, cfg))
    return out


def _peak_memory() -> int | None:
    stats = jax.devices()[0].memory_stats() or {}
    return stats.get("peak_bytes_in_use")


def _finished(cell: Cell, learner) -> bool:
    """Whether the cell trained to its program's last step or met its `stop_success` (its `train_eval.json` says so)."""
    path = runs.RunDir(cell.cfg.run_dir).train_eval
    if not path.is_file():
        return False
    result = json.loads(path.read_text())
    return result.get("env_steps") == learner.total_steps or bool(result.get("stopped_early"))


REACHED = 0.99  # the training success whose first chunk a table reports (env steps, the program's wall time)


def _reached(run_dir: Path, level: float = REACHED) -> tuple[int, float] | None:
    """(env steps, wall seconds) at the end of the first chunk of `run_dir`'s metrics.csv whose training
    success was at least `level`; None where none was (or no metrics are there)."""
    if not runs.RunDir(run_dir).metrics.is_file():
        return None
    m = curves.read_metrics(Path(run_dir))
    if "success_rate" not in m or not len(m["success_rate"]):
        return None
    hit = np.flatnonzero(np.nan_to_num(m["success_rate"], nan=0.0) >= level)
    return (int(m["env_steps"][hit[0]]), float(m["wall_time"][hit[0]])) if hit.size else None


def _aggregate(rows: list[dict], paper: str | None, todo: list[Cell]) -> list[dict]:
    """Mean and standard deviation over seeds of each (env, algo, row), with the paper's figures, and
    the env steps and wall seconds to the first chunk of training success REACHED (means over the seeds
    that reached it; `reached` counts them)."""
    out: dict[tuple, list] = {}
    for r, cell in zip(rows, todo, strict=True):
        if r.get("evaluation") is not None:
            out.setdefault((r["env"], r["algo"], r["row"]), []).append((r, cell))
    table = []
    for (env, algo, row), group in out.items():
        entry = {"env": env, "algo": algo, "row": row, "seeds": len(group)}
        for k in REPORTS.get(evaluation.protocol(env).name).figures:
            values = [v for g, _ in group if (v := g["evaluation"].get(k)) is not None]
            if values:
                entry[k], entry[f"{k}_std"] = float(np.mean(values)), float(np.std(values))
        entry["diverged"] = sum(g["status"] == "diverged" for g, _ in group)
        hits = [h for g, _ in group if (h := g.get("reached_at")) is not None]
        entry["reached"] = len(hits)
        if hits:
            entry["steps_to_reached"] = float(np.mean([h[0] for h in hits]))
            entry["seconds_to_reached"] = float(np.mean([h[1] for h in hits]))
        entry.update({f"paper_{k}": v for k, v in _paper(paper, group[0][1]).items()})
        table.append(entry)
    return table


def _markdown(record: dict) -> str:
    rows = record["rows"]
    shown = [k for k in _shown() if any(k in r or f"paper_{k}" in r for r in rows)] or ["rho_find"]
    lines = [
        f"# {record['table']} ({record['scale']} scale, {record['device']['device_kind']}, {record['date'][:10]})",
        "",
        "Ours: mean ± standard deviation over seeds; paper: its figure for the same cell.",
        "",
        f"Training success {REACHED:g}: the env steps and the program's wall time (setup and compilation "
        "included) at the end of the first chunk whose training episodes succeeded that often, means over "
        "the seeds that got there (how many); a figure no paper publishes.",
        "",
        "| env | algo | row | seeds | "
        + " | ".join(f"{k} | paper" for k in shown)
        + f" | training success {REACHED:g} at |",
        "| --- | --- | --- | --- | " + " | ".join("--- | ---" for _ in shown) + " | --- |",
    ]
    for r in rows:
        mark = f" ({r['diverged']} diverged)" if r["diverged"] else ""
        cells = []
        for k in shown:
            cells.append(f"{r[k]:.3f} ± {r[k + '_std']:.3f}" if k in r else "-")
            cells.append(f"{r['paper_' + k]:.3f}" if f"paper_{k}" in r else "-")
        if r.get("reached"):
            at = f"{r['steps_to_reached'] / 1e3:,.0f}k steps, {r['seconds_to_reached']:,.0f} s"
            cells.append(at + (f" ({r['reached']} of {r['seeds']})" if r["reached"] < r["seeds"] else ""))
        else:
            cells.append("not reached")
        lines.append(f"| {r['env']} | {r['algo']} | {r['row']} | {r['seeds']}{mark} | " + " | ".join(cells) + " |")
    kinds = Counter(c["device"] for c in record["cells"] if c.get("evaluation") is not None and "device" in c)
    if len(kinds) > 1:
        lines += ["", "Cells evaluated on: " + ", ".join(f"{k} ({n})" for k, n in kinds.most_common()) + "."]
    pending = [c for c in record["cells"] if c.get("evaluation") is None]
    if pending:
        lines += ["", f"{len(pending)} of {len(record['cells'])} cells not yet evaluated (run the command again)."]
    return "\n".join(lines) + "\n"


def _curves(record: dict, path: Path) -> None:
    """Success against env steps per env, a line per (algo, row): mean and band over seeds."""
    groups: dict[str, dict[str, list[Path]]] = {}
    for c in record["cells"]:
        if runs.RunDir(c["run_dir"]).metrics.is_file():
            groups.setdefault(c["env"], {}).setdefault(f"{c['algo']} {c['row']}", []).append(Path(c["run_dir"]))
    if groups:
        curves.seed_bands(groups, path, "success_rate")


KEPT = "the cells trained so far are kept; the same command goes on from them"  # an interrupt in the protocol


def protocol_sizes(table: str, scale: str, given: dict, env_names) -> dict:
    """{protocol name: its sizes} of the protocols of `env_names`, each from the table's `protocol:`
    mapping at `scale` (`given`: the `protocol.*` keys of `evaluate`), or one line naming the key."""
    out = {}
    for env in env_names:
        kind = evaluation.protocol(env)
        if kind.name not in out:
            try:
                out[kind.name] = cli.build(kind.sizes, given, "protocol.")
            except UsageError as e:
                raise UsageError(f"table {table}, scale {scale}: {e} (the {kind.name} protocol of env {env})") from None
    return out


def _evaluate(cells: list[Cell], rows: list[dict], planners: tuple, sizes: dict, plans: Path, console: Console) -> None:
    """Evaluate `cells` (those of one program: one compiled call for all, `evaluation.evaluate_runs`),
    the planners' paths kept in `plans` for every other cell and a continued table. Over several
    processes each evaluates every P-th cell on its own devices and writes their files; once all
    have, every process reads every cell's evaluation back."""
    own = sizes[evaluation.protocol(cells[0].env).name]  # the cells of one program: one env's protocol
    e_args = evaluation.Settings(protocol=own, planners=planners)
    mine = cells[jax.process_index() :: jax.process_count()]
    results = []
    if mine:
        lanes = f"{len(mine)} cells as lanes of one call" if len(mine) > 1 else "the cell"
        console.print(f"evaluating {lanes} by the protocol ...", highlight=False)
        with Progress(console=console) as progress:
            run_dirs = [c.cfg.run_dir for c in mine]
            results = interruptible(evaluation.evaluate_runs, run_dirs, e_args, progress=progress, plans=plans)
    for cell, result in zip(mine, results, strict=True):
        report.write_evaluation(cell.cfg.run_dir, result)
    distributed.barrier(f"mjxrl: cells evaluated from {cells[0].cfg.run_dir}")
    for cell, row in zip(cells, rows, strict=True):
        row["evaluation"] = _brief(json.loads(runs.RunDir(cell.cfg.run_dir).evaluation.read_text()))
        row["device"] = jax.devices()[0].device_kind  # a table continued on other machines holds several
        if row["status"] != "diverged":
            row["status"] = "evaluated"


def _previous(path: Path) -> dict | None:
    """The table's earlier record at `path`, where it was measured on this process' device."""
    try:
        record = json.loads(path.read_text())
        return record if record["device"]["device_kind"] == jax.devices()[0].device_kind else None
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _evaluated(path: Path) -> dict:
    """Run directory: the cell (status, evaluation, steps to REACHED) of every evaluated cell of the
    table's earlier record at `path`, on whatever device it was measured."""
    try:
        cells = json.loads(path.read_text())["cells"]
        return {
            c["run_dir"]: {k: c[k] for k in ("status", "evaluation", "reached_at", "device") if k in c}
            for c in cells
            if c.get("evaluation") is not None
        }
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def _seconds(record: dict | None, cells: list[str]) -> dict | None:
    """The phases' seconds of the program of exactly these cells in an earlier record of this table."""
    for g in (record or {}).get("groups", []):
        if sorted(g.get("cells", [])) == sorted(cells) and not g.get("stopped"):
            phases = ("setup", "compile", "train", "evaluation", "protocol")  # protocol: the table's evaluation
            return {k: g[f"{k}_seconds"] for k in phases if g.get(f"{k}_seconds") is not None}
    return None


def plan_lines(todo: list[Cell], built: list, previous: dict | None) -> list[str]:
    """What the programs `built` (`driver.build` of `todo`'s configs) run: each one's cells, lanes,
    traced values and env steps, and the time of each phase measured by the last run of the same
    program on this card (where there is one)."""
    lines = [f"{len(todo)} cells in {len(built)} program(s):"]
    for n, (index, p) in enumerate(built):
        cells = [todo[i] for i in index]
        first = p.cfgs[0]
        rows = ", ".join(dict.fromkeys(c.row for c in cells))
        envs = ", ".join(dict.fromkeys(c.env for c in cells))
        lines.append(
            f"  [{n + 1}] {first.algo_name} on {envs}, rows {rows}: {len(p)} cells x "
            f"{p.seeds} seed(s) = {p.lanes} lanes, {p.lanes * p.learner.total_steps:,} env steps; "
            f"traced: {', '.join(p.varying) or 'none'}"
        )
        seconds = _seconds(previous, [str(c.cfg.run_dir) for c in cells])
        if seconds:
            phases = ", ".join(f"{k} {v:.0f} s" for k, v in seconds.items())
            lines.append(f"      last run on this card: {phases} ({sum(seconds.values()):.0f} s)")
        else:
            lines.append("      no earlier run of this program on this card")
    return lines


def _check_output(path: Path, root: Path, overwrite: bool, table: str) -> None:
    """The table's files (`path`, the JSON, and the `.md` and `_curves.png` beside it) are replaced only
    when the JSON is this table's own (it names the table, and every cell it lists lies under this
    table's and scale's run root, and holds its run unless still pending or evaluated: a continuation,
    or another row of the same table) or with `overwrite=true`; a `.md` or figure of that name without
    the table's JSON is a user's."""
    if overwrite:
        return
    beside = [path.with_suffix(".md"), path.with_name(f"{path.stem}_curves.png")]
    if not path.is_file():
        held = [str(p) for p in beside if p.exists()]
        if held:
            raise UsageError(
                f"{', '.join(held)} exist(s) without the table's {path.name}; "
                "pass overwrite=true to replace, or out=DIR"
            )
        return
    try:
        record = json.loads(path.read_text())
        listed = [(Path(c["run_dir"]), _ran_here(c)) for c in record["cells"]] if record.get("table") == table else None
    except (ValueError, TypeError, KeyError, AttributeError):
        listed = None
    if listed is None or not all(d.is_relative_to(root) and (d.is_dir() or not ran) for d, ran in listed):
        held = ", ".join(str(p) for p in [path, *beside] if p.exists())
        raise UsageError(f"{held} exist(s) and are not this table's own; pass overwrite=true to replace, or out=DIR")


def _ran_here(cell: dict) -> bool:
    """Whether a table's cell must have its run directory here: it trained and was not evaluated
    (an evaluated cell may have been evaluated on another machine)."""
    return cell.get("status") != "pending" and cell.get("evaluation") is None


def _file_name(table: str, scale: str) -> str:
    """The stem of a table's JSON, .md and figure: the gpu scale's bare, the others suffixed."""
    return table if scale == "gpu" else f"{table}_{scale}"


@dataclasses.dataclass
class Table:
    """One reproduction of a table at a scale: its cells, their rows and the record it writes, in the
    steps `reproduce` takes (open, start, the cells an earlier call trained, training, finish)."""

    args: ReproduceArgs
    console: Console
    spec: dict  # the table file
    name: str  # the table's name
    todo: list[Cell]
    settings: dict  # the table's `protocol:` keys at this scale
    sizes: dict  # protocol name: its sizes from them
    planners: tuple
    built: list  # `driver.build`: (cell indices, Program) of every program
    previous: dict | None  # the record an earlier call wrote on this device
    evaluated: dict  # run directory: the cell an earlier record holds evaluated, whatever its machine
    record: dict = dataclasses.field(default_factory=dict)
    rows: list[dict] = dataclasses.field(default_factory=list)
    finished: list[bool] = dataclasses.field(default_factory=list)
    writer: bool = True
    tick: float = 0.0

    @property
    def file(self) -> str:  # the name of its JSON, .md and figure
        return _file_name(self.name, self.args.scale)

    @property
    def out(self) -> Path:
        return Path(self.args.out)

    @property
    def plans(self) -> Path:  # the planners' paths, solved once per configuration set
        return Path(self.args.runs) / self.name / self.args.scale / "plans"

    @classmethod
    def open(cls, args: ReproduceArgs, console: Console) -> "Table":
        """The table file read and checked, its cells' configs loaded and every program built once."""
        spec = load_table(args.table)
        name = spec.get("name", Path(args.table).stem)
        todo = cells(spec, name, args.scale, args.runs, args.rows, resolve_devices(spec, args.scale, args.devices))
        settings = spec["scales"][args.scale].get("protocol", {})
        sizes = protocol_sizes(name, args.scale, settings, {c.env for c in todo})
        path = Path(args.out) / f"{_file_name(name, args.scale)}.json"
        previous, evaluated = _previous(path), {} if args.overwrite else _evaluated(path)
        built = interruptible(driver.build, [c.cfg for c in todo])  # every program's env and learner, once
        planners = tuple(spec.get("planners", ()))
        return cls(args, console, spec, name, todo, settings, sizes, planners, built, previous, evaluated)

    def plan_text(self) -> str:
        devices = self.todo[0].cfg.run.devices if self.todo else "1"
        over = "" if devices == "1" else f", each program over {devices} devices"
        return f"table {self.name} ({self.args.scale}{over}): " + "\n".join(
            plan_lines(self.todo, self.built, self.previous)
        )

    def start(self) -> None:
        """The output checked, the record begun, the cells an earlier call evaluated read back."""
        args = self.args
        _check_output(
            self.out / f"{self.file}.json", Path(args.runs) / self.name / args.scale, args.overwrite, self.name
        )
        distributed.barrier("mjxrl: the table's output checked")  # before process 0 writes it
        self.writer = distributed.primary()  # over several processes, process 0 writes the table's files
        if self.writer:
            self.out.mkdir(parents=True, exist_ok=True)
        self.record = {
            "table": self.name,
            "scale": args.scale,
            **runtime.provenance(),
            "evaluate": self.settings,
            "groups": (self.previous or {}).get("groups", []),  # each program's phases, the latest run of each
            "cells": [],
            "rows": [],
        }
        self.rows = [
            {
                "env": c.env,
                "algo": c.algo,
                "row": c.row,
                "seed": c.seed,
                "run_dir": str(c.cfg.run_dir),
                "status": "pending",
            }
            for c in self.todo
        ]
        learner_of = {i: p.learner for index, p in self.built for i in index}
        self.finished = [_finished(c, learner_of[i]) for i, c in enumerate(self.todo)]
        for i, (r, c) in enumerate(zip(self.rows, self.todo, strict=True)):
            where = runs.RunDir(c.cfg.run_dir)
            if self.finished[i] and where.evaluation.is_file():
                r["status"], r["evaluation"] = "evaluated", _brief(json.loads(where.evaluation.read_text()))
                r["device"] = (self.evaluated.get(r["run_dir"]) or {}).get("device", jax.devices()[0].device_kind)
            elif not where.path.exists() and r["run_dir"] in self.evaluated:  # evaluated on another machine
                r.update(self.evaluated[r["run_dir"]])
                self.finished[i] = True
        self.write()
        self.console.print(self.plan_text(), highlight=False)

    def write(self) -> None:
        if not self.writer:
            return
        for r in self.rows:  # kept in the record, for a machine that will not have the run directory
            if r.get("evaluation") is not None and runs.RunDir(r["run_dir"]).metrics.is_file():
                r["reached_at"] = _reached(Path(r["run_dir"]))
        self.record["cells"], self.record["rows"] = self.rows, _aggregate(self.rows, self.spec.get("paper"), self.todo)
        self.record["peak_gpu_memory_bytes"] = _peak_memory()
        # whole or not at all: a machine killed mid-write, or a copy taken while it runs, never holds half a record
        for path, text in (
            (f"{self.file}.json", json.dumps(self.record, indent=2) + "\n"),
            (f"{self.file}.md", _markdown(self.record)),
        ):
            tmp = self.out / f".{path}.tmp"
            tmp.write_text(text)
            os.replace(tmp, self.out / path)

    def _evaluate(self, index: list[int]) -> None:
        todo, rows = [self.todo[i] for i in index], [self.rows[i] for i in index]
        _evaluate(todo, rows, self.planners, self.sizes, self.plans, self.console)

    def evaluate_late(self) -> None:
        """The cells an earlier call trained but stopped before evaluating, program by program."""
        late = [i for i in range(len(self.todo)) if self.finished[i] and self.rows[i].get("evaluation") is None]
        for index in program.plan([self.todo[i].cfg for i in late]) if late else []:
            for k in index:
                self.rows[late[k]]["status"] = "finished"
            try:
                self._evaluate([late[k] for k in index])
            except KeyboardInterrupt:
                raise Interrupted(KEPT) from None
            self.write()

    def after(self, train: list[int], index: list[int], outcomes: list[dict]) -> None:
        """A program's cells have trained: its phases recorded, then (unless stopped) its evaluation."""
        cells_of = [train[i] for i in index]
        mine = sorted(self.rows[i]["run_dir"] for i in cells_of)
        groups = [g for g in self.record["groups"] if sorted(g.get("cells", [])) != mine]
        phases = ("setup_seconds", "compile_seconds", "train_seconds", "evaluation_seconds")
        groups.append(
            {
                "cells": [self.rows[i]["run_dir"] for i in cells_of],
                "stopped": any(o["status"] == "stopped" for o in outcomes),
                **{k: outcomes[0].get(k) for k in phases},
                "seconds": round(time.perf_counter() - self.tick, 2),
            }
        )
        self.record["groups"] = groups
        for i, o in zip(cells_of, outcomes, strict=True):
            self.rows[i]["status"] = o["status"]
        self.write()
        if all(o["status"] != "stopped" for o in outcomes):
            tick = time.perf_counter()
            self._evaluate(cells_of)
            groups[-1]["protocol_seconds"] = round(time.perf_counter() - tick, 2)
            self.write()
        self.tick = time.perf_counter()

    def programs(self, train: list[int]) -> list:
        """The programs of the cells left to train: one whose cells all train again is the one built;
        one split by an earlier call (some of its cells finished) is built anew for the rest."""
        position = {i: k for k, i in enumerate(train)}
        out = []
        for index, p in self.built:
            left = [position[i] for i in index if i in position]
            if left:
                whole = len(left) == len(index)
                cfgs = {i: c for i, c in zip(index, p.cfgs, strict=True)}  # padded as the whole program pads them
                out.append((left, p if whole else program.Program([cfgs[train[k]] for k in left])))
        return out

    def train(self) -> None:
        """Every cell not finished trained, program by program, each evaluated once it has."""
        train = [i for i in range(len(self.todo)) if not self.finished[i]]
        for i in train:  # a cell stopped before its first checkpoint has nothing to continue from
            where = runs.RunDir(self.todo[i].cfg.run_dir)
            if self.writer and where.path.is_dir() and not runs.checkpoint_steps(where.checkpoints):
                shutil.rmtree(where.path)
        distributed.barrier("mjxrl: cells without a checkpoint cleared")
        if not train:
            return
        self.tick = time.perf_counter()
        deadline = time.time() + self.args.time_limit if self.args.time_limit else float("inf")
        after = functools.partial(self.after, train)
        cfgs = [self.todo[i].cfg for i in train]
        try:
            driver.train(cfgs, deadline, self.console, after, self.programs(train), start_missing=True)
        except Interrupted as e:
            self.write()
            raise Interrupted(f"{e}; the same command continues") from None
        except KeyboardInterrupt:  # in a program's evaluation by the protocol: its trained cells are kept
            self.write()
            raise Interrupted(KEPT) from None

    def finish(self) -> dict:
        if self.writer:
            _curves(self.record, self.out / f"{self.file}_curves.png")
        self.write()
        done = sum(r.get("evaluation") is not None for r in self.rows)
        self.console.print(
            f"{done}/{len(self.rows)} cells evaluated -> {self.out / (self.file + '.json')}", highlight=False
        )
        return self.record


def reproduce(args: ReproduceArgs, console: Console | None = None) -> dict:
    """Train, evaluate and tabulate every cell of the table `args.table` at `args.scale` (see the
    module's docstring); the table's record, also written to `<out>/<name>.json` and `.md`. It prints
    nothing but to `console` (the command gives `distributed.console()`: process 0's stderr); with
    `args.plan`, the record holds the plan's text and nothing runs."""
    table = Table.open(args, console if console is not None else Console(quiet=True))
    if args.plan:
        return {"table": table.name, "scale": args.scale, "planned": True, "plan": table.plan_text()}
    table.start()
    table.evaluate_late()
    table.train()
    return table.finish()


def _shown() -> tuple[str, ...]:
    return tuple(dict.fromkeys(k for name in REPORTS.names() for k in REPORTS.get(name).shown))


def _brief(result: dict) -> dict:
    """What a table keeps of a cell's evaluation: its protocol's figures (`REPORTS`), the smoothness'."""
    keep = {k: result[k] for k in (*REPORTS.get(result["protocol"]).figures, "env_steps", "seconds") if k in result}
    for k in ("rho_joint", "rho_cartesian", "configs_compared"):
        if k in result.get("smoothness", {}):
            keep[k] = result["smoothness"][k]
    return keep
