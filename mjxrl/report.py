"""`DIR/report.md`, a run's page: its config, final metrics, learning curves, videos, evaluation.

Written by `python -m mjxrl.train` at the end of a run and again by `python -m mjxrl.evaluate`
(with the evaluation's table and videos), from the files the run directory holds.
"""

import json
from pathlib import Path

import yaml

from mjxrl.runs import RunDir

KEY_ALGO = ("total_steps", "num_envs", "batch_size", "learning_rate", "unroll_length", "discount")


def write(run_dir: Path) -> Path:
    run_dir = Path(run_dir)
    where = RunDir(run_dir)
    cfg = yaml.safe_load(where.config.read_text())
    env, algo = cfg["env"], cfg["algo"]
    lines = [f"# {algo['name']} on {env['name']}", "", f"Run directory `{run_dir}`.", "", "## Config", ""]
    lines += ["| key | value |", "| --- | --- |"]
    lines += [f"| seed | {cfg.get('seed')} |", f"| seeds | {cfg.get('seeds')} |", f"| network | {cfg.get('network')} |"]
    lines += [f"| algo.{k} | {algo[k]} |" for k in KEY_ALGO if k in algo]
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
