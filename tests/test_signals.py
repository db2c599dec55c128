"""Ctrl-C and SIGTERM stop a command within two seconds in any phase, compiling included: one line,
exit status 130 (143 for SIGTERM), no traceback (each command a real process, its SIGINT at Python's
default, the signal sent once its stderr shows the phase)."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.conftest import TINY_OMNI

ROOT = Path(__file__).resolve().parents[1]


def _stop(words: list[str], phase: str, sig: int, cwd: Path, after: float = 0.5) -> tuple[int, float, list[str]]:
    """(exit status, seconds from the signal to the exit, stderr lines) of `python -m WORDS` signalled
    `after` seconds past the first stderr line holding `phase`."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", *words],
        cwd=cwd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    lines, seen = [], threading.Event()

    def read():
        for line in proc.stderr:
            lines.append(line.rstrip("\n"))
            if phase in line:
                seen.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert seen.wait(300), f"never reached {phase!r}: {lines[-20:]}"
        time.sleep(after)
        assert proc.poll() is None, f"ended before the signal: {lines[-20:]}"
        sent = time.monotonic()
        proc.send_signal(sig)
        code = proc.wait(60)
        took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(5)
    return code, took, [x for x in lines if x.strip()]


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_plan_panda_stops_within_two_seconds_while_it_compiles_or_plans(tmp_path, sig, status):
    words = ["mjxrl.plan", "panda", "n=20000", "planner=rrtc", "planner.nodes=128", "planner.max_iters=64"]
    code, took, err = _stop(words, "planning 20000 problems", sig, tmp_path, after=3.0)
    assert code == status and took <= 2.0, (code, took, err[-5:])
    assert err[-1] == "interrupted" and not any("Traceback" in x for x in err), err[-10:]


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_train_stops_within_two_seconds_while_it_compiles(tmp_path, sig, status):
    run_dir = tmp_path / "run"
    code, took, err = _stop(["mjxrl.train", *TINY_OMNI, f"run_dir={run_dir}"], "initialising", sig, tmp_path)
    assert code == status and took <= 2.0, (code, took, err[-5:])
    assert err[-1] == "interrupted" and not any("Traceback" in x for x in err), err[-10:]
    time.sleep(3)  # no crash afterwards: the process is gone, nothing else was written
    assert {p.name for p in run_dir.iterdir()} <= {"checkpoints"} if run_dir.exists() else True
