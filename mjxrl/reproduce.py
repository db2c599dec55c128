"""Reproduce a paper's table: `python -m mjxrl.reproduce table=safety [scale=gpu|cpu|smoke] [time_limit=S]`.

A table is declared in `mjxrl/paper_tables/<name>.yaml` (`mjxrl.reproduction` says how): every env x algo
x row x seed is a cell with its own run directory, `runs/<table>/<scale>/<env>/<algo>/<row>/seed<k>`;
cells that share array shapes train as one compiled program; each trained cell is evaluated by its
env's protocol, and `<out>/<table>[_<scale>].json`, `.md` and `_curves.png` are rewritten as cells end.
`rows=A,B` runs those rows only; `time_limit=S` stops at the first chunk boundary after S seconds,
every running cell saved, and the same command again continues. On a machine without a GPU, a scale's
`host_devices: N` splits the CPU into N single-threaded devices and each program's lanes over them
(`devices=1` keeps one device; `devices=` names a count or all).
"""

import os
import sys

from mjxrl import cli, distributed, runtime
from mjxrl.reproduction import ReproduceArgs, host_devices, load_table, reproduce


def _main(argv: list[str]) -> int:
    args, _ = cli.parse(ReproduceArgs, argv)
    if args.devices == "auto" and cli.is_own_process() and os.environ.get("MJXRL_DISTRIBUTED") != "1":
        # the scale's host devices, before JAX starts (a test's call leaves its process as it is)
        runtime.split_cpu(host_devices(load_table(args.table), args.scale), single_threaded=True)
    runtime.configure()
    cli.writable(args.runs, "runs", directory=True)
    cli.writable(args.out, "out", directory=True)
    record = reproduce(args, distributed.console())
    if args.plan:
        print(record["plan"])
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    return cli.main(_main, lambda: cli.help_text(__doc__, ReproduceArgs), argv)


if __name__ == "__main__":
    sys.exit(cli.own_process(main))
