"""Evaluate a trained run by its env's protocol: `python -m mjxrl.evaluate run=DIR [key=value ...]`.

The protocol is the one registered with the run's env (`mjxrl.evaluation` says which; its sizes are the
`protocol.*` keys below): the thesis' rho_find, rho_collide and smoothness against the planners for the
Panda envs, the navigation paper's primitive table for omni_primitive, the means of the episode metrics
elsewhere. Writes DIR/evaluation.json and .md (the papers' figures beside ours) and rewrites
DIR/report.md; video=true renders video_episodes GIFs into DIR/videos/ (needs MUJOCO_GL=egl or osmesa).

    python -m mjxrl.evaluate run=outputs/DATE/TIME
    python -m mjxrl.evaluate run=DIR protocol.n_configs=100 protocol.repeats=2 planners=none video=true
"""

import dataclasses
import sys
from pathlib import Path

from rich.console import Console

from mjxrl import cli, report, runs, runtime
from mjxrl.evaluation import Settings, check_video, describe, evaluate_run, priors, protocol, protocols, stages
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


@dataclasses.dataclass(frozen=True)
class _NoKeys:  # the protocol.* words are parsed alone, once the run's protocol is known
    pass


def _main(argv: list[str]) -> int:
    runtime.configure()
    sized = [w for w in argv if w.startswith("protocol.")]
    args, sections = cli.parse(EvaluateArgs, [w for w in argv if w not in sized], {"planner": PlannerConfig()})
    json_path = _output(args)
    if args.video:
        check_video()  # before the work, not after it
    cfg = runs.read_config(args.run)  # refuse a missing or foreign directory before saying anything
    args = dataclasses.replace(
        args, protocol=cli.parse(_NoKeys, sized, {"protocol": protocol(cfg.env_name).sizes()})[1]["protocol"]
    )
    console = Console(stderr=True)
    rates, settings = Rates(), Settings(**{f.name: getattr(args, f.name) for f in dataclasses.fields(Settings)})
    said, each = rates.forecast(stages(settings, cfg.env_name, cfg.env), priors(cfg.env_name))
    console.print(
        f"evaluating {args.run}: {describe(settings, cfg.env_name, said, cfg.env)} ...", highlight=False, soft_wrap=True
    )
    progress = Progress(each)
    try:
        result = cli.interruptible(evaluate_run, args.run, settings, sections["planner"], progress)
    finally:
        progress.close()
    rates.record(progress.finished)
    report.write_evaluation(args.run, result, json_path)
    figures = protocol(cfg.env_name).summary(result)
    sm = result.get("smoothness")
    if sm and sm["rho_joint"] is not None:
        figures += f"  rho_joint {sm['rho_joint']:.3f}  rho_cartesian {sm['rho_cartesian']:.3f}"
    print(f"{result['algo']} on {result['env']}: {figures}  ({result['seconds']:.0f} s in all) -> {json_path}")
    return 0


def _usage() -> str:
    lines = [cli.help_text(__doc__, EvaluateArgs, {"planner": PlannerConfig()})]
    for kind, envs in protocols():
        lines += ["", f"protocol.KEY of the {kind.name} protocol (env {', '.join(envs)}):"]
        lines += cli.keys_table(kind.sizes, "protocol.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    return cli.main(_main, _usage, argv)


if __name__ == "__main__":
    sys.exit(cli.own_process(main))
