"""The errors a user acts on, apart from the command line that reports them: the library raises them,
`mjxrl.cli.main` prints each as one line (exit status 2, or 130/143 for an interrupt); and the marks of
what a user must give (a required key, a grid cell), which the library's argument dataclasses use; and
`interruptible`, which keeps Ctrl-C prompt while the library compiles or computes."""

import dataclasses
import threading
from collections.abc import Callable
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


def interruptible(fn: Callable, *args, **kwargs):
    """`fn(*args, **kwargs)` on a thread of its own while this one waits, so that Ctrl-C (which Python
    delivers only between its own steps, never inside a compilation or an XLA call) stops the wait
    at once; the thread is left to the process's end (a command ends with `os._exit`)."""
    if threading.current_thread() is not threading.main_thread():
        return fn(*args, **kwargs)
    out: dict = {}

    def run():
        try:
            out["value"] = fn(*args, **kwargs)
        except BaseException as e:  # noqa: BLE001 (re-raised in the caller's thread)
            out["error"] = e

    worker = threading.Thread(target=run, daemon=True, name=getattr(fn, "__name__", "work"))
    worker.start()
    while worker.is_alive():
        worker.join(0.05)
    if "error" in out:
        raise out["error"]
    return out["value"]
