"""Export a trained policy: `python -m mjxrl.export run=DIR format=onnx|npz [seed_index=0]`.

The deterministic policy of the run's newest checkpoint is traced into a list of array operations
(its observation normaliser and action bound included; constant parts folded) and written to
`DIR/export/`:
  format=onnx  `policy.onnx`: input `obs` float32 [batch, obs_dim]; outputs `action` float32
               [batch, act_dim] in the env's [-1, 1] and `command` = action x `action_scale` (the
               env's physical units: rad/s of the joints or wheels). Run it with onnxruntime.
  format=npz   `policy.npz` (every constant) and `program.json` (the operations), run by
               `mjxrl.numpy_policy.NumpyPolicy(DIR/export)` with NumPy alone, on machines without jax.
Both write `metadata.json` beside: env and its config, algorithm, the input and output names and
shapes, the observation's layout, the action scale, and per format its files, training step and
difference from JAX. Each export is checked against the
JAX policy on random observations before the command returns (it fails above 1e-4).

`mjxrl.runs.load_policy(DIR)` returns the run's policy as a NumPy-in, NumPy-out callable (JAX inside).
An existing export of the other format is kept.
"""

import dataclasses
import sys
from pathlib import Path

from mjxrl import cli, runs, runtime
from mjxrl.exporter import export


@dataclasses.dataclass(frozen=True)
class ExportArgs:
    run: Path = cli.required("DIR")  # a run directory written by python -m mjxrl.train
    format: str = "onnx"  # onnx | npz
    seed_index: int = 0  # which seed of a seeds=K run

    def __post_init__(self):
        if self.format not in ("onnx", "npz"):
            raise ValueError(f"format must be onnx or npz, got {self.format!r}")


def _main(argv: list[str]) -> int:
    runtime.configure()
    args, _ = cli.parse(ExportArgs, argv)
    if runs.RunDir(args.run).config.is_file():  # (else `export` says what is wrong, alone on its line)
        cli.writable(runs.RunDir(args.run).export, "run", directory=True)
        print(
            f"exporting {args.run} as {args.format} (tracing the policy, checking it against JAX) ...", file=sys.stderr
        )
    meta = cli.interruptible(export, args.run, args.format, args.seed_index)
    print(
        f"exported {meta['algo']} on {meta['env']} ({meta['env_steps']:,} steps) as {meta['format']} -> "
        f"{runs.RunDir(args.run).export} (max difference from the JAX policy {meta['max_abs_difference_vs_jax']:.1e})"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.main(_main, lambda: cli.help_text(__doc__, ExportArgs), argv)


if __name__ == "__main__":
    sys.exit(cli.own_process(main))
