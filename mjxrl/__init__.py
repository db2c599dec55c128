"""mjxrl: massively parallel robot learning and planning on MuJoCo MJX and JAX.

The application, on top of `robots` (models, kinematics, collision, path metrics), `envs`, `agents`
and `planners`. Its modules are of two kinds: the commands named in `COMMANDS` (`python -m mjxrl.NAME`),
each of which parses its `key=value` words and calls one library function, and the library, every
other module, which the commands, the benchmarks and a user's program import (nothing imports a
command; `tests/test_layout.py` holds this). Importing it has no side effects and needs no jax
(`mjxrl.numpy_policy` runs exported policies with NumPy alone); programs that use the library call
`mjxrl.runtime.configure()` first.
"""

COMMANDS = ("train", "evaluate", "export", "plan", "navigate", "plot", "reproduce")
