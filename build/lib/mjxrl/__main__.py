"""`python -m mjxrl`: the commands, one line each; `python -m mjxrl NAME ...` runs `python -m mjxrl.NAME ...`."""

import ast
import runpy
import sys
from pathlib import Path

from mjxrl import COMMANDS, cli

HERE = Path(__file__).resolve().parent


def summary(name: str) -> str:
    """The first line of a command's docstring, read without importing it (no JAX to start)."""
    doc = ast.get_docstring(ast.parse((HERE / f"{name}.py").read_text())) or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def overview() -> str:
    lines = [f"mjxrl {cli.version()}: massively parallel robot learning and planning on MuJoCo MJX and JAX", ""]
    lines += [f"  {name:<10} {summary(name)}" for name in COMMANDS]
    lines += ["", "Each command answers --help (its keys, defaults and notes) and --version."]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(overview())
        return 0
    if argv[0] == "--version":
        print(f"mjxrl {cli.version()}")
        return 0
    if argv[0] not in COMMANDS:
        print(f"error: unknown command {argv[0]!r}; commands: {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    sys.argv = [f"python -m mjxrl.{argv[0]}", *argv[1:]]
    runpy.run_module(f"mjxrl.{argv[0]}", run_name="__main__", alter_sys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
