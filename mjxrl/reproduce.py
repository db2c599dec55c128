"""Reproduce a paper's table: `python -m mjxrl.reproduce table=safety [scale=gpu|cpu|smoke] [time_limit=S]`.

A table is declared in `configs/table/<name>.yaml`: its envs, algorithms, seeds, rows (named sets of
overrides, e.g. the paper's settings and ours), the training budgets and evaluation sizes per scale
(a scale may narrow the envs, algorithms and seeds) and the paper whose figures stand beside ours.
Every env x algo x row x seed is a cell with its own run directory,
`runs/<table>/<scale>/<env>/<algo>/<row>/seed<k>`; cells that share array shapes train as one
compiled program (`mjxrl.sweeps`). A trained cell is evaluated by its env's protocol
(`python -m mjxrl.evaluate`, its `evaluation.json` in the cell's directory), and after every
evaluated cell `<out>/<table>[_<scale>].json` and `.md` are rewritten (the gpu scale's files carry no
suffix), with a learning-curve figure `<table>[_<scale>]_curves.png` (mean and band over seeds).

`time_limit=S` stops at the first chunk boundary after S seconds, every running cell saved; the same
command again continues every cell from its checkpoints and skips the cells already evaluated.
"""

import dataclasses
import datetime
import json
import platform
import sys
import time
from importlib import metadata
from pathlib import Path

import jax
import numpy as np
import yaml
from rich.console import Console

from mjxrl import cli, config, curves, evaluate, papers, runs, runtime, sweeps, tables
from mjxrl.cli import UsageError

TABLES = config.CONFIG_DIR / "table"
SCALES = ("gpu", "cpu", "smoke")
PAPERS = {"safety": papers.THESIS_SAFETY}  # a table's `paper`: {env: {algo: (rho_find, rho_collide)}}
SUMMARY = ("rho_find", "rho_collide", "collide_episodes", "configs_found", "mean_jd_success", "mean_cd_success")


@dataclasses.dataclass(frozen=True)
class ReproduceArgs:
    table: str = cli.required("NAME")  # a table of configs/table/ (safety, smoothness, primitives) or a .yaml file
    scale: str = "gpu"  # gpu | cpu | smoke: the budgets and sizes of the table's scale
    time_limit: float | None = None  # seconds; stop after saving at a chunk boundary (run again to go on)
    runs: Path = Path("runs")  # root of the cells' run directories
    out: Path = Path("benchmarks/results")  # where the table's JSON, markdown and figure go

    def __post_init__(self):
        if self.scale not in SCALES:
            raise ValueError(f"scale must be one of {', '.join(SCALES)}, got {self.scale!r}")
        if self.time_limit is not None and self.time_limit <= 0:
            raise ValueError(f"time_limit must be > 0 seconds, got {self.time_limit}")


@dataclasses.dataclass(frozen=True)
class Cell:
    env: str
    algo: str
    row: str
    seed: int
    cfg: config.Config


def load_table(name: str) -> dict:
    """The table `configs/table/<name>.yaml`, or the table file `name` (a path ending in .yaml)."""
    path = Path(name) if name.endswith((".yaml", ".yml")) else TABLES / f"{name}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in TABLES.glob("*.yaml")))
        raise UsageError(f"unknown table {name!r}; tables: {known}")
    table = yaml.safe_load(path.read_text())
    for key in ("envs", "algos", "seeds", "rows", "scales"):
        if key not in table:
            raise UsageError(f"{path}: the table needs a '{key}' entry")
    return table


def cells(table: dict, name: str, scale: str, root: Path) -> list[Cell]:
    """Every cell of the table at `scale`, each config loaded and checked (nothing runs before all are)."""
    if scale not in table["scales"]:
        raise UsageError(f"table {name} has no scale {scale!r}; it has: {', '.join(table['scales'])}")
    s = table["scales"][scale]
    envs, algos, seeds = s.get("envs", table["envs"]), s.get("algos", table["algos"]), s.get("seeds", table["seeds"])
    rows = s.get("rows", table["rows"])
    out = []
    for env in envs:
        for algo in algos:
            for row in rows:
                for seed in seeds:
                    run_dir = Path(root) / name / scale / env / algo / row / f"seed{seed}"
                    overrides = [f"env={env}", f"algo={algo}", *s.get("train", []), *(rows[row] or [])]
                    overrides += [f"seed={seed}", "resume=true", f"hydra.run.dir={run_dir}"]
                    try:
                        cfg = config.load(overrides)
                    except UsageError as e:
                        raise UsageError(f"table {name}, cell {env}/{algo}/{row}/seed{seed}: {e}") from None
                    out.append(Cell(env, algo, row, seed, cfg))
    return out


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for package in ("jax", "jaxlib", "mujoco", "mujoco-mjx", "flax", "optax"):
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = None
    return out


def _peak_memory() -> int | None:
    stats = jax.devices()[0].memory_stats() or {}
    return stats.get("peak_bytes_in_use")


def _finished(cell: Cell) -> bool:
    path = runs.RunDir(cell.cfg.run_dir).train_eval
    if not path.is_file():
        return False
    _, learner = runs.build(cell.cfg)
    return json.loads(path.read_text()).get("env_steps") == learner.total_steps


def _aggregate(rows: list[dict], paper: dict) -> list[dict]:
    """Mean and standard deviation over seeds of each (env, algo, row), with the paper's figures."""
    out = {}
    for r in rows:
        if r.get("evaluation") is None:
            continue
        key = (r["env"], r["algo"], r["row"])
        out.setdefault(key, []).append(r)
    table = []
    for (env, algo, row), group in out.items():
        entry = {"env": env, "algo": algo, "row": row, "seeds": len(group)}
        for k in SUMMARY:
            values = [g["evaluation"].get(k) for g in group]
            values = [v for v in values if v is not None]
            if values:
                entry[k], entry[f"{k}_std"] = float(np.mean(values)), float(np.std(values))
        entry["diverged"] = sum(g["status"] == "diverged" for g in group)
        if env in paper and algo in paper[env]:
            entry["paper_rho_find"], entry["paper_rho_collide"] = paper[env][algo]
        table.append(entry)
    return table


def _markdown(record: dict) -> str:
    lines = [
        f"# {record['table']} ({record['scale']} scale, {record['device']['device_kind']}, {record['date'][:10]})",
        "",
        "| env | algo | row | rho_find | rho_collide | seeds | paper rho_find | paper rho_collide |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]

    def cell(r, k):
        return f"{r[k]:.3f} ± {r[k + '_std']:.3f}" if k in r else "-"

    for r in record["rows"]:
        paper = [f"{r[k]:.3f}" if k in r else "-" for k in ("paper_rho_find", "paper_rho_collide")]
        mark = f" ({r['diverged']} diverged)" if r["diverged"] else ""
        lines.append(
            f"| {r['env']} | {r['algo']} | {r['row']} | {cell(r, 'rho_find')} | {cell(r, 'rho_collide')} | "
            f"{r['seeds']}{mark} | {paper[0]} | {paper[1]} |"
        )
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


def reproduce(args: ReproduceArgs, console: Console | None = None) -> dict:
    console = console or Console(stderr=True)
    table = load_table(args.table)
    table_name = table.get("name", Path(args.table).stem)
    todo = cells(table, table_name, args.scale, args.runs)
    scale = table["scales"][args.scale]
    settings = scale.get("evaluate", {})
    try:
        evaluate.EvaluateArgs(run=Path("."), planners=(), **settings)
    except (TypeError, ValueError) as e:
        raise UsageError(f"table {table_name}, scale {args.scale}: evaluate: {e}") from None
    planners = tuple(table.get("planners", ()))
    name = table_name if args.scale == "gpu" else f"{table_name}_{args.scale}"
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    device = jax.devices()[0]
    record = {
        "table": table_name,
        "scale": args.scale,
        "command": "python -m mjxrl.reproduce " + " ".join(sys.argv[1:]),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "device": {"platform": device.platform, "device_kind": device.device_kind},
        "versions": _versions(),
        "evaluate": settings,
        "groups": [],
        "cells": [],
        "rows": [],
    }
    paper = PAPERS.get(table.get("paper"), {})
    rows = [
        {"env": c.env, "algo": c.algo, "row": c.row, "seed": c.seed, "run_dir": str(c.cfg.run_dir), "status": "pending"}
        for c in todo
    ]
    for r, c in zip(rows, todo, strict=True):
        where = runs.RunDir(c.cfg.run_dir)
        if where.evaluation.is_file() and _finished(c):
            r["status"], r["evaluation"] = "evaluated", _brief(json.loads(where.evaluation.read_text()))

    def write():
        record["cells"], record["rows"] = rows, _aggregate(rows, paper)
        record["peak_gpu_memory_bytes"] = _peak_memory()
        (out / f"{name}.json").write_text(json.dumps(record, indent=2) + "\n")
        (out / f"{name}.md").write_text(_markdown(record))

    write()
    deadline = time.time() + args.time_limit if args.time_limit else float("inf")
    groups = sweeps.plan([c.cfg for c in todo])
    ran = False
    console.print(f"table {table_name} ({args.scale}): {len(todo)} cells in {len(groups)} program(s)")
    for n, index in enumerate(groups):
        if all(rows[i]["status"] == "evaluated" for i in index):
            continue
        if time.time() >= deadline and ran:  # every call trains one chunk at least
            break
        ran = True
        group = [todo[i] for i in index]
        first = group[0]
        console.print(f"[program {n + 1}/{len(groups)}] {first.env} {first.algo} {first.row}: {len(group)} cells")
        tick = time.perf_counter()
        if all(_finished(c) for c in group):
            trained = [{"status": "finished"} for _ in group]
        else:
            trained = sweeps.train_group([c.cfg for c in group], deadline, console)
            record["groups"].append(
                {
                    "cells": [rows[i]["run_dir"] for i in index],
                    **{k: trained[0].get(k) for k in ("setup_seconds", "compile_seconds", "train_seconds")},
                    "seconds": round(time.perf_counter() - tick, 2),
                }
            )
        for i, t in zip(index, trained, strict=True):
            rows[i]["status"] = t["status"]
        write()
        if any(t["status"] == "stopped" for t in trained):
            break
        for i in index:
            e_args = evaluate.EvaluateArgs(run=Path(rows[i]["run_dir"]), planners=planners, **settings)
            result = evaluate.evaluate_run(e_args)
            where = runs.RunDir(rows[i]["run_dir"])
            where.evaluation.write_text(json.dumps(result, indent=2) + "\n")
            where.evaluation_md.write_text(tables.markdown(result))
            rows[i]["evaluation"] = _brief(result)
            if rows[i]["status"] != "diverged":
                rows[i]["status"] = "evaluated"
            write()
    _curves(record, out / f"{name}_curves.png")
    write()
    done = sum(r.get("evaluation") is not None for r in rows)
    console.print(f"{done}/{len(rows)} cells evaluated -> {out / (name + '.json')}", highlight=False)
    return record


def _brief(result: dict) -> dict:
    keep = {k: result[k] for k in (*SUMMARY, "env_steps", "seconds") if k in result}
    if "smoothness" in result:
        keep["smoothness"] = {k: v for k, v in result["smoothness"].items() if not isinstance(v, dict | list)}
    return keep


def _main(argv: list[str]) -> int:
    runtime.configure()
    args, _ = cli.parse(ReproduceArgs, argv)
    reproduce(args)
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    return cli.main(_main, lambda: cli.help_text(__doc__, ReproduceArgs), argv)


if __name__ == "__main__":
    sys.exit(main())
