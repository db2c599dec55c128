"""`DIR/report.md`, a run's page: its config, final metrics, learning curves, videos, evaluation;
and `write_evaluation`, the one writer of an evaluation into a run.

The report is written at the end of training and again with every evaluation written into the run
(with the evaluation's table and videos), from the files the run directory holds.
"""

import json
from pathlib import Path

import yaml

from mjxrl import tables
from mjxrl.registry import REPORTS
from mjxrl.runs import RunDir


def write(run_dir: Path) -> Path:
    run_dir = Path(run_dir)
    where = RunDir(run_dir)
    cfg = yaml.safe_load(where.config.read_text())
    env, algo = cfg["env"], cfg["algo"]
    lines = [f"# {algo['name']} on {env['name']}", "", f"Run directory `{run_dir}`.", "", "## Config", ""]
    lines += ["| key | value |", "| --- | --- |"]
    lines += [f"| seed | {cfg.get('seed')} |", f"| seeds | {cfg.get('seeds')} |", f"| network | {cfg.get('network')} |"]
    lines += [f"| algo.{k} | {v} |" for k, v in algo.items() if k != "name"]
    lines += [f"| env.{k} | {v} |" for k, v in env.items() if k != "name"]
    lines += ["", "Full config: `config.yaml`.", ""]
    if where.train_eval.is_file():
        ev = json.loads(where.train_eval.read_text())
        lines += [
            "## Final metrics",
            "",
            f"{ev.get('env_steps', 0):,} environment steps in "
            f"{ev.get('train_seconds', 0):.0f} s of training ({ev.get('setup_seconds', 0):.0f} s setup); "
            f"deterministic evaluation with seed {ev['eval_seed']}:",
            "",
        ]
        lines += ["| policy | episodes | success rate | mean return |", "| --- | --- | --- | --- |"]
        for name, key in (("trained", "policy"), ("uniform random", "random_policy")):
            r = ev[key]
            success = f"{r['success_rate']:.3f}" if "success_rate" in r else "-"
            lines.append(f"| {name} | {r.get('episodes', '-')} | {success} | {r['mean_return']:.3f} |")
        lines.append("")
    if where.curves.is_file():
        lines += ["## Learning curves", "", "![learning curves](learning_curves.png)", ""]
    videos = sorted(p.name for p in where.videos.glob("*.gif"))
    if videos:
        lines += ["## Videos", ""] + [f"- [{v}](videos/{v})" for v in videos] + [""]
    if where.evaluation_md.is_file():
        body = where.evaluation_md.read_text().splitlines()
        lines += ["## Evaluation", ""] + [("#" + line if line.startswith("#") else line) for line in body] + [""]
    where.report.write_text("\n".join(lines) + "\n")
    return where.report


def write_evaluation(run_dir: Path, result: dict, path: Path | None = None) -> Path:
    """An evaluation into a run: `path` (default DIR/evaluation.json), its markdown beside it (the
    papers' figures beside ours), and, when it is the run's own, the report's Evaluation section.
    `python -m mjxrl.evaluate`, `reproduce` and the benchmarks all write through this."""
    where = RunDir(run_dir)
    path = Path(path) if path is not None else where.evaluation
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2) + "\n")
    path.with_suffix(".md").write_text(tables.markdown(result, REPORTS.get(result["protocol"])))
    if path.resolve() == where.evaluation.resolve():
        write(run_dir)
    return path
