"""Train an agent: `python -m mjxrl.train env=panda algo=sac [key=value ...]`.

The run directory (`run_dir=DIR`, default outputs/DATE/TIME) receives what `mjxrl.runs` lists:
config, metrics, checkpoints, the final evaluation beside a random policy, learning curves, a report.
`resume=true` continues the run in DIR from its newest checkpoint.

    python -m mjxrl.train -m algo=sac,td3 seed=0,1     one run per combination (multirun), in
                                                       run_dir=DIR/N (default multirun/DATE/TIME/N);
                                                       runs that differ only in their seed and the env's
                                                       traceable keys train as one program (mjxrl.program)
"""

import sys
from pathlib import Path

import yaml

from mjxrl import cli, config, distributed, driver, runs, runtime

MULTIRUN = ("-m", "--multirun")


def _load(words: list[str], run_dir=None) -> config.Config:
    try:
        return config.load(words, run_dir)
    except cli.UsageError as e:
        if any("," in w.partition("=")[2] for w in words):
            raise cli.UsageError(
                f"{e} (several values sweep only as a multirun: python -m mjxrl.train -m ...)"
            ) from None
        raise


def _multirun(argv: list[str]) -> list[config.Config]:
    roots = [a.partition("=")[2] for a in argv if a.startswith("run_dir=")]
    argv = [a for a in argv if not a.startswith("run_dir=")]
    root = Path(roots[-1]) if roots else config.default_run_dir("multirun")
    jobs = config.expand(argv)
    cfgs = [config.load(job, root / str(i)) for i, job in enumerate(jobs)]  # every job checked first
    for cfg in cfgs:
        runs.check_start(cfg)
    if distributed.primary():  # over several processes, process 0 writes the files
        root.mkdir(parents=True, exist_ok=True)
        jobs_yaml = yaml.safe_dump({str(i): job for i, job in enumerate(jobs)}, sort_keys=False)
        (root / "multirun.yaml").write_text(jobs_yaml)
        print(f"{len(jobs)} runs in {len(driver.plan(cfgs))} compiled program(s) -> {root}", file=sys.stderr)
    return cfgs


def _main(argv: list[str]) -> int:
    runtime.configure()
    argv = config.renamed(argv)
    config.once(argv)
    cfgs = _multirun(argv[1:]) if argv and argv[0] in MULTIRUN else [_load(argv)]
    try:
        outcomes = driver.train(cfgs)
    except cli.Interrupted as e:
        again = [a for a in argv if not a.startswith(("resume=", "run_dir="))]
        where = cfgs[0].run_dir if len(cfgs) == 1 else Path(cfgs[0].run_dir).parent
        raise cli.Interrupted(
            f"{e}; continue with: python -m mjxrl.train {' '.join(again)} run_dir={where} resume=true"
        ) from None
    for cfg, outcome in zip(cfgs, outcomes, strict=True):
        result = outcome["result"]
        if not distributed.primary():
            break
        key = "success_rate" if "success_rate" in result["policy"] else "mean_return"
        ours, rand = result["policy"][key], result["random_policy"][key]
        print(
            f"eval ({cfg.run.eval_episodes} episodes, seed {cfg.run.eval_seed}): {key.replace('_', ' ')} {ours:.3f} "
            f"(random policy {rand:.3f}) -> {runs.RunDir(cfg.run_dir).train_eval}",
            file=sys.stderr,
        )
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    shown = [a for a in argv if a not in ("-h", "--help", *MULTIRUN)]
    return cli.main(_main, lambda: config.help_text(__doc__, shown), argv)


if __name__ == "__main__":
    sys.exit(cli.own_process(main))
