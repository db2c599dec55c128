"""The errors a user acts on, apart from the command line that reports them: the library raises them,
`mjxrl.cli.main` prints each as one line (exit status 2, or 130/143 for an interrupt); and the marks of
what a user must give (a required key, a grid cell), which the library's argument dataclasses use."""

import dataclasses
from typing import Any


class UsageError(ValueError):
    """Input a user must change; the message is one line."""


class Interrupted(Exception):
    """Ctrl-C (SIGINT) or a scheduler's SIGTERM, handled: the message says what was kept and how to go on."""


RESUME_HINT = "resume=true continues from the newest checkpoint"  # the tail of every distributed failure's line


REQUIRED = object()  # the default of a key that must be given


def required(help_default: str = "") -> Any:
    """A dataclass field without default: `mjxrl.cli.parse` refuses a command line that omits it."""
    return dataclasses.field(default=REQUIRED, metadata={"shown": help_default})


def parse_cell(text: str, key: str) -> tuple[int, int]:
    """`r,c` as (row, column)."""
    parts = text.split(",")
    try:
        r, c = (int(p) for p in parts)
    except ValueError:
        raise UsageError(f"{key} must be two integers 'row,col', got {text!r}") from None
    return r, c
