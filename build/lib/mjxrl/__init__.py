"""mjxrl: massively parallel robot learning and planning on MuJoCo MJX and JAX.

The application, on top of `robots` (models, kinematics, collision, path metrics), `envs`, `agents`
and `planners`. Its modules are of two kinds: the commands named in `COMMANDS` (`python -m mjxrl.NAME`),
each of which parses its `key=value` words and calls one library function, and the library, every
other module, which the commands, the benchmarks and a user's program import (nothing imports a
command; `tests/test_layout.py` holds this). Importing it needs no jax (`mjxrl.numpy_policy` runs
exported policies with NumPy alone) and has no side effects, but one: in a `python -m mjxrl.NAME`
process, Ctrl-C or SIGTERM while the command's modules are still being imported ends it with one line
(`mjxrl.cli.main` takes the signals over once the command starts). Programs that use the library call
`mjxrl.runtime.configure()` first.
"""

import os
import signal
import sys

COMMANDS = ("train", "evaluate", "export", "plan", "navigate", "plot", "reproduce")


def _stopped_while_importing(signum, frame):  # nothing to keep yet: one line, the signal's status
    sys.stderr.write("interrupted\n")
    sys.stderr.flush()
    os._exit(143 if signum == signal.SIGTERM else 130)


if sys.argv[:1] == ["-m"]:  # `python -m mjxrl[.NAME]` is locating its module: a command's process
    for _signal in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(_signal) in (signal.default_int_handler, signal.SIG_DFL):
            signal.signal(_signal, _stopped_while_importing)
