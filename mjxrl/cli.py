"""One command-line dialect for every command: `python -m mjxrl.CMD [key=value ...]`.

A command declares its keys as a frozen dataclass (defaults, types, a comment per field); `parse`
turns `key=value` words into an instance, `section.key=value` words into the dataclasses of its
sections (`planner.*`, `grid.*`, ...), and bad input into one `UsageError` line naming what is
allowed. `help_text` lists every key with its default and its comment. `main` runs a command's body
with `--help` and the one-line errors (exit status 2) handled alike.

Values: integers (`100000`, `1e5`, `100_000`), numbers, `true`/`false`, strings, paths, comma lists
(`planners=rrt,prm`; `none` for an empty one), and `none` for an optional value.
"""

import dataclasses
import importlib.metadata
import inspect
import math
import os
import re
import signal
import sys
import threading
import types
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mjxrl
from mjxrl.errors import (  # noqa: F401 (the doors' names for them)
    REQUIRED,
    RESUME_HINT,
    Interrupted,
    UsageError,
    interruptible,
    parse_cell,
    required,
)
from mjxrl.supervise import peer_failed, supervise


def field_help(cls: type) -> dict[str, str]:
    """{field: its trailing `# comment`} from the source of the dataclass `cls` and of the dataclasses it
    extends (empty if none)."""
    out = {}
    for klass in reversed([k for k in getattr(cls, "__mro__", (cls,)) if dataclasses.is_dataclass(k)]):
        try:
            source = inspect.getsource(klass)
        except (OSError, TypeError):
            continue
        for line in source.splitlines():
            m = re.match(r"\s+(\w+)\s*:[^#=]+(?:=[^#]*)?#\s*(.*)$", line)
            if m:
                out[m.group(1)] = m.group(2).strip()
    return out


def _inner(annotation: Any) -> tuple[Any, bool]:
    """(the type, whether None is allowed) of an annotation like `int | None`."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(annotation) if a is not type(None)]
        return options[0], len(options) < len(typing.get_args(annotation))
    return annotation, False


INT_MAX = 2**31 - 1  # JAX's integers are 32-bit unless x64 is on: every count a program holds fits one


def _int32(number: int, key: str, value: Any) -> int:
    if not -INT_MAX - 1 <= number <= INT_MAX:
        raise UsageError(f"{key} must be at most {INT_MAX:,} in size (a 32-bit integer), got {value!r}")
    return number


def convert(value: Any, annotation: Any, key: str) -> Any:
    """`value` (a command-line string, or a YAML scalar) as `annotation`, or a UsageError."""
    kind, optional = _inner(annotation)
    if optional and (value is None or (isinstance(value, str) and value.lower() in ("none", "null"))):
        return None
    if typing.get_origin(kind) is tuple:
        if isinstance(value, list | tuple):
            return tuple(str(v) for v in value)
        text = str(value)
        return () if text in ("", "none") else tuple(p for p in text.split(",") if p)
    if kind is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        raise UsageError(f"{key} must be true or false, got {value!r}")
    if kind is int:
        if isinstance(value, bool):
            raise UsageError(f"{key} must be an integer, got {value!r}")
        if isinstance(value, int):
            return _int32(value, key, value)
        try:
            number = float(str(value).replace("_", "")) if not isinstance(value, float) else value
        except ValueError:
            raise UsageError(f"{key} must be an integer, got {value!r}") from None
        if not math.isfinite(number) or not number.is_integer():
            raise UsageError(f"{key} must be an integer, got {value!r}")
        return _int32(int(number), key, value)
    if kind is float:
        if isinstance(value, bool):
            raise UsageError(f"{key} must be a number, got {value!r}")
        try:
            number = float(str(value).replace("_", "")) if not isinstance(value, int | float) else float(value)
        except (ValueError, OverflowError):
            raise UsageError(f"{key} must be a number, got {value!r}") from None
        if not math.isfinite(number):
            raise UsageError(f"{key} must be a finite number, got {value!r}")
        return number
    if kind is Path:
        return Path(str(value))
    if kind is str:
        if isinstance(value, str):
            return value
        if isinstance(value, int | float) and not isinstance(value, bool):
            return str(value)
        raise UsageError(f"{key} must be a string, got {value!r}")
    return value


def build(cls: type, values: dict, prefix: str = "") -> Any:
    """An instance of the frozen dataclass `cls` from `values` (converted key by key); a UsageError
    names an unknown key, a wrong type, or what `cls.__post_init__` refused."""
    hints = typing.get_type_hints(cls)
    allowed = [f.name for f in dataclasses.fields(cls)]
    unknown = [k for k in values if k not in allowed]
    if unknown:
        raise UsageError(f"unknown key '{prefix}{unknown[0]}'; allowed: {', '.join(prefix + a for a in allowed)}")
    kwargs = {k: convert(v, hints[k], prefix + k) for k, v in values.items()}
    for f in dataclasses.fields(cls):
        if f.default is REQUIRED and f.name not in kwargs:
            shown = f.metadata.get("shown") or "..."
            raise UsageError(f"{prefix}{f.name}={shown} is required ({field_help(cls).get(f.name, f.name)})")
    try:
        return cls(**kwargs)
    except ValueError as e:
        raise UsageError(str(e).splitlines()[0]) from None


def split(argv: list[str]) -> list[tuple[str, str]]:
    """`key=value` words as pairs; anything else is a UsageError."""
    pairs = []
    for word in argv:
        key, eq, value = word.partition("=")
        if not eq or not key:
            raise UsageError(f"'{word}' is not of the form key=value")
        pairs.append((key, value))
    return pairs


def parse(spec: type, argv: list[str], sections: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
    """(spec instance, {section: instance}) of `key=value` words.

    `sections` maps a prefix to the default instance of its dataclass: `planner.nodes=512` sets the
    field `nodes` of `sections["planner"]`. A field of `spec` whose metadata says `section` is no key of its
    own (the command sets it from a section it parses itself: `evaluate`'s `protocol.*`).
    """
    sections = sections or {}
    own, parts = {}, {name: {} for name in sections}
    taken = [f.name for f in dataclasses.fields(spec) if not f.metadata.get("section")]
    for key, value in split(argv):
        head, dot, rest = key.partition(".")
        if dot and head in sections:
            if rest in parts[head]:
                raise UsageError(f"{key} is given twice")
            parts[head][rest] = value
        elif key in own:
            raise UsageError(f"{key} is given twice")
        else:
            own[key] = value
    unknown = [k for k in own if k not in taken]
    if unknown:
        allowed = [name + "=..." for name in taken] + [f"{s}.KEY=..." for s in sections]
        raise UsageError(f"unknown key '{unknown[0]}'; allowed: {', '.join(allowed)}")
    args = build(spec, own)
    built = {}
    for name, default in sections.items():
        current = {f.name: getattr(default, f.name) for f in dataclasses.fields(default)}
        built[name] = build(type(default), {**current, **parts[name]}, f"{name}.")
    return args, built


def writable(path: Path | str, key: str, directory: bool = False) -> None:
    """Refuse, before any work, an output `key=path` the command could not write at its end: a file
    named where a directory is (or, with `directory`, a directory where a file is), a path under a
    file, or a place that takes no files. Nothing is created: the nearest existing folder on the way
    is tried with a temporary file, removed at once."""
    import tempfile

    path = Path(path)
    if path.exists() and path.is_dir() != directory:
        what = "a directory" if path.is_dir() else "a file"
        raise UsageError(f"{key}={path} is {what}; {key} names {'a directory' if directory else 'a file'}")
    folder = path if directory and path.is_dir() else path.parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise UsageError(f"{key}={path} lies under {folder}, which is a file")
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as e:
        raise UsageError(f"{key}={path}: cannot write under {folder} ({e.strerror or e})") from None


def _shown(f: dataclasses.Field, default: Any) -> str:
    if default is REQUIRED:
        return f.metadata.get("shown") or "(required)"
    if isinstance(default, tuple):
        return ",".join(default) or "none"
    if isinstance(default, bool):
        return str(default).lower()
    return "none" if default is None else str(default)


def keys_table(cls: type, prefix: str = "", instance: Any = None, skip: Any = ()) -> list[str]:
    """One line per field of `cls` (but those in `skip`): `prefix.key=default   comment`, the required
    ones first."""
    notes = field_help(cls)
    lines = []
    fields = [f for f in dataclasses.fields(cls) if f.name not in skip]
    for f in sorted(fields, key=lambda f: f.default is not REQUIRED):
        default = getattr(instance, f.name) if instance is not None else f.default
        if default is dataclasses.MISSING:
            default = f.default_factory() if f.default_factory is not dataclasses.MISSING else REQUIRED
        word = f"{prefix}{f.name}={_shown(f, default)}"
        lines.append(f"  {word:<34} {notes.get(f.name, '')}".rstrip())
    return lines


def help_text(doc: str, spec: type | None = None, sections: dict[str, Any] | None = None) -> str:
    """A command's `--help`: its docstring, then every key with its default and comment (a section given
    as None is the command's to list)."""
    lines = [inspect.cleandoc(doc), ""]
    if spec is not None:
        lines += [
            "Keys:",
            *keys_table(spec, skip=[f.name for f in dataclasses.fields(spec) if f.metadata.get("section")]),
        ]
    for name, default in (sections or {}).items():
        if default is None:
            continue
        lines += ["", f"{name}.KEY ({type(default).__name__}):", *keys_table(type(default), f"{name}.", default)]
    return "\n".join(lines)


def version() -> str:
    """The installed package's version (the source tree's, when it runs uninstalled)."""
    try:
        return importlib.metadata.version("mjxrl")
    except importlib.metadata.PackageNotFoundError:
        pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
        found = re.search(r'^version = "([^"]+)"', pyproject.read_text(), re.M) if pyproject.is_file() else None
        return found.group(1) if found else "unknown"


_STOPPED_BY = {"status": 130}  # 130 after Ctrl-C, 143 after SIGTERM
_OWN_PROCESS = {"on": False}  # set by `own_process`: a command run as the process (not called by a test)


def own_process(main: Callable[[], int]) -> int:
    """A command's entry as a script: `main()` as the process's own, whose interrupt ends it at once (its line
    printed and its files written: threads still compiling or computing would otherwise keep it, or
    crash it, while the interpreter shuts down)."""
    _OWN_PROCESS["on"] = True
    return main()


def is_own_process() -> bool:
    """Whether the running command is the process's own (`own_process`), not one a test calls: such
    a command may still set what JAX reads as it starts (`runtime.split_cpu`)."""
    return _OWN_PROCESS["on"]


def _terminate(signum, frame):  # a scheduler's SIGTERM is handled as Ctrl-C, its status kept
    _STOPPED_BY["status"] = 143
    raise KeyboardInterrupt


def main(body: Callable[[list[str]], int | None], usage: Callable[[], str], argv: list[str] | None = None) -> int:
    """Run `body(argv)` as a command: `-h`/`--help` prints `usage()`; a UsageError (or another error a
    user can act on: a missing file, say) prints one line and returns 2; Ctrl-C or SIGTERM prints one
    line (what was kept, and how to go on where the command says) and returns 130."""
    command = _OWN_PROCESS["on"]  # the process's own command: an interrupt ends the process at once
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--version" in argv:
        print(f"mjxrl {version()}")
        return 0
    if any(a in ("-h", "--help") for a in argv):
        print(usage())
        return 0
    if os.environ.get("MJXRL_DISTRIBUTED") == "1" and "MJXRL_SUPERVISED" not in os.environ and argv == sys.argv[1:]:
        return supervise()
    previous = signal.getsignal(signal.SIGTERM) if threading.current_thread() is threading.main_thread() else None
    if previous is not None:
        signal.signal(signal.SIGTERM, _terminate)
        if signal.getsignal(signal.SIGINT) is mjxrl._stopped_while_importing:  # Ctrl-C as KeyboardInterrupt again
            signal.signal(signal.SIGINT, signal.default_int_handler)
    _STOPPED_BY["status"] = 130
    try:
        return body(argv) or 0
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except (Interrupted, KeyboardInterrupt) as e:
        print(f"interrupted: {e}" if isinstance(e, Interrupted) else "interrupted", file=sys.stderr)
        if command:  # what was kept is written; threads still compiling or computing end with the process
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(_STOPPED_BY["status"])
        return _STOPPED_BY["status"]
    except Exception as e:
        if not peer_failed(e):
            raise
        first = str(e).strip().splitlines()[0][:200] if str(e).strip() else type(e).__name__
        print(
            f"error: a step shared with the run's other processes failed ({first}); is every process "
            f"still running? {RESUME_HINT}",
            file=sys.stderr,
            flush=True,
        )
        os._exit(1)  # JAX's runtime would abort at exit, its peer gone
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
