"""A distributed run's processes (`MJXRL_DISTRIBUTED=1`) under supervision: the command runs again as a
child whose output is relayed, so that every way a process of the run ends is one line."""

import os
import re
import signal
import sys
import threading

from mjxrl.errors import RESUME_HINT

# JAX's runtime's error logs (absl: `E1218 10:54:07.109890  32618 file.cc:289] ...`): once one comes,
# the process is ending, and what follows is the runtime's detail (stack traces, gRPC status lines)
_RUNTIME_ERROR = re.compile(r"^([EF]\d{4} \d\d:\d\d:\d\d\.\d+\s+\d+ \S+:\d+\]|Additional GRPC error)")
_RUNTIME_INFO = re.compile(r"^(\[Gloo\] Rank \d+ is connected|[IW]\d{4} \d\d:\d\d:\d\d\.\d+\s+\d+ \S+:\d+\])")


def die_with_parent() -> None:  # in the child: SIGKILL when the supervising process dies (Linux)
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, 9)  # PR_SET_PDEATHSIG, SIGKILL
    except (OSError, AttributeError):
        pass


def supervise() -> int:
    """Run this command again as a child process and relay its output; once JAX's runtime logs an
    error (another process of the run failed or was killed, and the runtime ends this one), only our
    own one-line messages pass, and when the runtime ends the child without one, say so in one. A
    distributed run's processes (`MJXRL_DISTRIBUTED=1`) go through here, so that every way one ends
    is one line. The child dies with its supervisor (a `kill -9` of either ends both)."""
    import subprocess

    env = {**os.environ, "MJXRL_SUPERVISED": "1"}
    child = subprocess.Popen(
        [sys.executable, *sys.orig_argv[1:]], env=env, stderr=subprocess.PIPE, text=True, preexec_fn=die_with_parent
    )
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the terminal's Ctrl-C reaches the child as well
        signal.signal(signal.SIGTERM, lambda signum, frame: child.send_signal(signal.SIGTERM))
    said = failing = False
    for line in child.stderr:
        ours = line.startswith(("error:", "interrupted"))
        failing |= bool(_RUNTIME_ERROR.match(line))
        if ours or not (failing or _RUNTIME_INFO.match(line)):
            said |= ours
            sys.stderr.write(line)
            sys.stderr.flush()
    code = child.wait()
    if code not in (0, 1, 2, 130) and not said:
        who = f"process {os.environ.get('JAX_PROCESS_ID', '?')} of {os.environ.get('JAX_NUM_PROCESSES', '?')}"
        print(
            f"error: {who}: JAX's runtime ended it (exit {code}): another process of the run failed or was "
            f"killed; {RESUME_HINT}",
            file=sys.stderr,
        )
        return 1
    return code


def peer_failed(e: Exception) -> bool:
    """Whether `e` is the runtime's error for a collective whose other process is gone (a distributed
    run only: `MJXRL_DISTRIBUTED=1`)."""
    return os.environ.get("MJXRL_DISTRIBUTED") == "1" and type(e).__name__ == "JaxRuntimeError"
