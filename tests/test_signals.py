"""Ctrl-C and SIGTERM stop a command within two seconds in any phase, compiling included: one line,
exit status 130 (143 for SIGTERM), no traceback (each command a real process, its SIGINT at Python's
default, the signal sent once its stderr shows the phase)."""

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.conftest import TINY_OMNI, TINY_PANDA

ROOT = Path(__file__).resolve().parents[1]


def _stop(words: list[str], phase: str | None, sig: int, cwd: Path, after: float = 0.5) -> tuple[int, float, list[str]]:
    """(exit status, seconds from the signal to the exit, stderr lines) of `python -m WORDS` signalled
    `after` seconds past the first stderr line holding `phase` (None: past the process's start)."""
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
            if phase is not None and phase in line:
                seen.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    if phase is None:
        seen.set()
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


def _clean(code: int, took: float, err: list[str], status: int = 130, line: str = "interrupted") -> None:
    assert code == status and took <= 2.0, (code, took, err[-5:])
    assert err and err[-1].startswith(line) and not any("Traceback" in x for x in err), err[-10:]


@pytest.mark.parametrize("phase, after", [(None, 0.3), ("exporting", 1.0)])  # importing its modules; exporting
def test_export_stops_within_two_seconds_in_any_phase(tiny_panda_run, tmp_path, phase, after):
    run = shutil.copytree(tiny_panda_run, tmp_path / "run")  # the shared run's export/ left alone
    _clean(*_stop(["mjxrl.export", f"run={run}"], phase, signal.SIGINT, tmp_path, after=after))


def test_evaluate_stops_within_two_seconds_while_it_runs_episodes(tiny_panda_run, tmp_path):
    words = ["mjxrl.evaluate", f"run={tiny_panda_run}", "protocol.n_configs=200", "protocol.repeats=10"]
    words.append("planners=none")
    _clean(*_stop(words, "rho_find episodes", signal.SIGTERM, tmp_path, after=1.0), status=143)


def test_navigate_stops_within_two_seconds_while_it_runs(tmp_path):
    words = ["mjxrl.navigate", f"map={ROOT / 'envs' / 'omni' / 'maps' / 'lab.txt'}", "n=8", f"out={tmp_path}"]
    _clean(*_stop(words, None, signal.SIGINT, tmp_path, after=8.0))
    assert not (tmp_path / "navigation.json").exists()


def test_plan_grid_stops_within_two_seconds_while_it_solves(tmp_path):
    big = tmp_path / "big.txt"
    big.write_text("S" + "." * 1199 + "\n" + ("." * 1200 + "\n") * 1198 + "." * 1199 + "G\n")
    _clean(*_stop(["mjxrl.plan", "grid", f"map={big}"], "value iteration on 1200 x 1200", signal.SIGINT, tmp_path))


TABLE = """
name: sig
paper: safety
envs: [panda]
algos: [sac]
seeds: [0]
rows:
  ours: []
scales:
  smoke:
    train: [{train}]
    protocol: {{n_configs: 200, repeats: 10, safety_configs: 200, batch: 500}}
"""


@pytest.mark.parametrize("phase", ["initialising", "rho_find episodes"])  # compiling; the protocol's episodes
def test_reproduce_stops_within_two_seconds_and_says_what_goes_on(tmp_path, phase):
    table = tmp_path / "sig.yaml"
    table.write_text(TABLE.format(train=", ".join(TINY_PANDA[2:])))
    words = ["mjxrl.reproduce", f"table={table}", "scale=smoke", f"runs={tmp_path / 'runs'}", f"out={tmp_path}"]
    _clean(*_stop(words, phase, signal.SIGINT, tmp_path, after=1.0), line="interrupted: the cells trained so far")
    cell = tmp_path / "runs" / "sig" / "smoke" / "panda" / "sac" / "ours" / "seed0"
    assert (cell / "train_eval.json").is_file() == (phase != "initialising")


def test_train_stops_within_two_seconds_while_it_trains_and_keeps_what_it_logged(tmp_path):
    run_dir = tmp_path / "run"
    words = ["mjxrl.train", *TINY_OMNI[:-3], "algo.total_steps=400000", "algo.num_chunks=2500", "checkpoint_every=1000"]
    # signalled after the first progress line ("steps 320/400k 1,234/s ..."), not the header ("... env steps ->"),
    # whose line also holds "steps ": under load the first chunk may end more than 1.5 s after the header
    code, took, err = _stop([*words, f"run_dir={run_dir}"], "/s ", signal.SIGINT, tmp_path, after=1.5)
    _clean(code, took, err, line="interrupted: saved at")
    assert "resume=true" in err[-1], err[-3:]
    saved = sorted(int(p.name) for p in (run_dir / "checkpoints").iterdir() if p.name.isdigit())
    logged = [int(line.split(",")[0]) for line in (run_dir / "metrics.csv").read_text().splitlines()[1:]]
    assert saved and saved[-1] == logged[-1], (saved, logged[-3:])
