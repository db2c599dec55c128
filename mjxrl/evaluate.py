"""Evaluate a trained run by its env's protocol: `python -m mjxrl.evaluate run=DIR [key=value ...]`.

The protocol is the one registered with the run's env (`mjxrl.evaluation` says which): the thesis'
rho_find, rho_collide and smoothness against the planners for the Panda envs, the navigation paper's
primitive table for omni_primitive, the means of the episode metrics elsewhere. Writes
DIR/evaluation.json and DIR/evaluation.md (the papers' figures beside ours) and rewrites DIR/report.md;
video=true renders video_episodes of the evaluation's episodes into DIR/videos/*.gif (needs
MUJOCO_GL=egl or osmesa).

    python -m mjxrl.evaluate run=outputs/DATE/TIME
    python -m mjxrl.evaluate run=DIR n_configs=100 repeats=2 planners=none video=true
"""

import dataclasses
import sys
from pathlib import Path

from rich.console import Console

from mjxrl import cli, report, runs, runtime
from mjxrl.evaluation import Settings, check_video, describe, evaluate_run, stages
from mjxrl.progress import Progress, Rates
from planners.sampling import PlannerConfig


@dataclasses.dataclass(frozen=True)
class EvaluateArgs(Settings):
    run: Path = cli.required("DIR")  # a run directory written by python -m mjxrl.train
    out: Path | None = None  # the evaluation's JSON (default DIR/evaluation.json; .md beside)
    overwrite: bool = False  # replace an existing evaluation file


def _output(args: EvaluateArgs) -> Path:
    json_path = args.out or runs.RunDir(args.run).evaluation
    if json_path.exists() and not args.overwrite:
        raise cli.UsageError(f"{json_path} exists already; pass overwrite=true to replace it, or out=FILE.json")
    cli.writable(json_path, "out")
    return json_path


def _main(argv: list[str]) -> int:
    runtime.configure()
    args, sections = cli.parse(EvaluateArgs, argv, {"planner": PlannerConfig()})
    json_path = _output(args)
    if args.video:
        check_video()  # before the work, not after it
    cfg = runs.read_config(args.run)  # refuse a missing or foreign directory before saying anything
    console = Console(stderr=True)
    rates = Rates()
    said, each = rates.forecast(stages(args, cfg.env_name))
    console.print(f"evaluating {args.run}: {describe(args, cfg.env_name, said)} ...", highlight=False, soft_wrap=True)
    progress = Progress(each)
    try:
        settings = Settings(**{f.name: getattr(args, f.name) for f in dataclasses.fields(Settings)})
        result = cli.interruptible(evaluate_run, args.run, settings, sections["planner"], progress)
    finally:
        progress.close()
    rates.record(progress.finished)
    report.write_evaluation(args.run, result, json_path)
    if "primitives" in result:
        figures = f"success {result['success_rate']:.3f} over {len(result['primitives'])} primitives"
    elif "rho_find" in result:
        figures = f"rho_find {result['rho_find']:.3f}  rho_collide {result['rho_collide']:.3f}"
        sm = result.get("smoothness")
        if sm and sm["rho_joint"] is not None:
            figures += f"  rho_joint {sm['rho_joint']:.3f}  rho_cartesian {sm['rho_cartesian']:.3f}"
    else:
        figures = f"mean return {result.get('mean_return', float('nan')):.3f}"
    print(f"{result['algo']} on {result['env']}: {figures}  ({result['seconds']:.0f} s in all) -> {json_path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    usage = lambda: cli.help_text(__doc__, EvaluateArgs, {"planner": PlannerConfig()})  # noqa: E731
    return cli.main(_main, usage, argv)


if __name__ == "__main__":
    sys.exit(cli.own_process(main))
