"""One run over several processes on JAX's distributed runtime, as the README starts it: two processes on
localhost (`MJXRL_DISTRIBUTED=1`, the coordinator's address, the count and the id), each with one or two
CPU devices. The run must compute what the one-process run computes, write its files once, resume on
another process count, and end in one line when a process dies."""

import csv
import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import TINY_OMNI

ROOT = Path(__file__).resolve().parents[1]
COMPARED = ("approx_kl", "policy_loss", "value_loss", "entropy", "return", "dist_err")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def slurm_job_id() -> int:
    """A SLURM job id whose coordinator port (JAX: 61440 + id % 4096) is free on this host."""
    for job in random.sample(range(4096), 4096):
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", 61440 + job))
            except OSError:
                continue
            return job
    raise RuntimeError("no free port in 61440-65535")


def launch(
    words: list[str],
    processes: int = 2,
    devices_each: int = 1,
    timeout: str = "20",
    command: str = "mjxrl.train",
    slurm: bool = False,
    started: int | None = None,
) -> list:
    """`python -m COMMAND WORDS` as `processes` processes of one run (Popen objects, output piped): with
    the README's variables, or with those `srun` sets for its tasks on one node (`slurm`), which JAX
    reads by itself; only the first `started` of them where given)."""
    port, job = free_port(), slurm_job_id()
    out = []
    for i in range(processes if started is None else started):
        env = {
            **{k: v for k, v in os.environ.items() if not k.startswith(("SLURM_", "JAX_"))},
            "MJXRL_DISTRIBUTED": "1",
            "MJXRL_DISTRIBUTED_TIMEOUT": timeout,
            "XLA_FLAGS": f"--xla_force_host_platform_device_count={devices_each}",
        }
        if slurm:
            env |= {"SLURM_JOB_ID": str(job), "SLURM_STEP_NODELIST": "localhost", "SLURM_NTASKS": str(processes)}
            env |= {"SLURM_PROCID": str(i), "SLURM_LOCALID": str(i), "SLURM_STEP_NUM_NODES": "1"}
        else:
            env |= {"JAX_COORDINATOR_ADDRESS": f"127.0.0.1:{port}", "JAX_NUM_PROCESSES": str(processes)}
            env["JAX_PROCESS_ID"] = str(i)
        out.append(
            subprocess.Popen(
                [sys.executable, "-m", command, *words],
                cwd=ROOT,
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
        )
    return out


def finish(procs: list, timeout: float = 600) -> list[tuple[int, str]]:
    results = []
    for p in procs:
        _, err = p.communicate(timeout=timeout)
        results.append((p.returncode, err))
    return results


def rows(run_dir: Path) -> list[dict]:
    with (run_dir / "metrics.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def assert_same_training(a: Path, b: Path) -> None:
    ra, rb = rows(a), rows(b)
    assert [r["env_steps"] for r in ra] == [r["env_steps"] for r in rb]
    for x, y in zip(ra, rb, strict=True):
        for k in COMPARED:
            np.testing.assert_allclose(float(y[k]), float(x[k]), rtol=1e-3, atol=1e-5, err_msg=k)


@pytest.mark.slow
def test_two_processes_train_what_one_process_trains_write_it_once_and_resume_on_one(tmp_path, tiny_omni_run):
    run_dir = tmp_path / "run"
    results = finish(launch([*TINY_OMNI, "devices=all", "checkpoint_every=1", f"run_dir={run_dir}"]))
    for code, err in results:
        assert code == 0, err[-3000:]
    assert_same_training(tiny_omni_run, run_dir)
    for name in ("config.yaml", "train_eval.json", "report.md", "learning_curves.png"):
        assert (run_dir / name).is_file(), name
    assert sorted(p.name for p in (run_dir / "checkpoints").iterdir()) == ["160", "80"]
    (_, first), (_, second) = results
    assert "eval (4 episodes" in first and "initialising" in first
    assert "eval (" not in second and "initialising" not in second  # process 1 says nothing of its own
    assert "Traceback" not in first + second

    # resumed by one process, as if both had been stopped after the first chunk's checkpoint
    shutil.rmtree(run_dir / "checkpoints" / "160")
    (run_dir / "train_eval.json").unlink()
    words = [*TINY_OMNI, "checkpoint_every=1", f"run_dir={run_dir}", "resume=true"]
    out = subprocess.run([sys.executable, "-m", "mjxrl.train", *words], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "resumed from the checkpoint at 80 env steps" in out.stderr
    assert_same_training(tiny_omni_run, run_dir)


@pytest.mark.slow
def test_two_processes_of_two_devices_each_train_what_one_process_trains(tmp_path, tiny_omni_run):
    """Started as `srun --ntasks=2` starts them (SLURM's variables, no JAX_* ones)."""
    run_dir = tmp_path / "run"
    for code, err in finish(launch([*TINY_OMNI, "devices=all", f"run_dir={run_dir}"], devices_each=2, slurm=True)):
        assert code == 0, err[-3000:]
    assert_same_training(tiny_omni_run, run_dir)


TWO_CELLS = """
name: two_cells
envs: [omni_primitive]
algos: [ppo]
seeds: [0, 1]
rows:
  ours: []
scales:
  smoke:
    train: [{train}]
    protocol: {{runs: 2}}
"""


@pytest.mark.slow
def test_a_table_over_two_processes_splits_its_cells_and_each_evaluates_as_alone(tmp_path, optimized):
    """Two cells (seeds 0 and 1, the lanes of one program) on two processes of one device each: a lane
    a device in training, a cell a process in the evaluation; the table written once, and every cell's
    evaluation the one `python -m mjxrl.evaluate` gives the cell alone (in this process, compiled at the
    full level as the launched commands compile: at the suite's lowest the two programs round apart)."""
    from mjxrl import evaluate

    table = tmp_path / "two_cells.yaml"
    table.write_text(TWO_CELLS.format(train=", ".join(TINY_OMNI[2:])))
    words = [f"table={table}", "scale=smoke", f"runs={tmp_path / 'runs'}", f"out={tmp_path / 'out'}", "devices=all"]
    (code0, first), (code1, second) = finish(launch(words, command="mjxrl.reproduce"))
    assert code0 == 0 and code1 == 0, first[-3000:] + second[-3000:]
    assert "Traceback" not in first + second
    assert "2/2 cells evaluated" in first and "cells evaluated" not in second  # process 1 says nothing
    record = json.loads((tmp_path / "out" / "two_cells_smoke.json").read_text())
    assert [c["status"] for c in record["cells"]] == ["evaluated", "evaluated"]
    cells = tmp_path / "runs" / "two_cells" / "smoke" / "omni_primitive" / "ppo" / "ours"
    for seed in (0, 1):
        cell = cells / f"seed{seed}"
        assert json.loads((cell / "train_eval.json").read_text())["cells_in_program"] == 2
        alone = tmp_path / f"alone{seed}.json"
        assert evaluate.main([f"run={cell}", "protocol.runs=2", f"out={alone}"]) == 0
        split, mine = json.loads((cell / "evaluation.json").read_text()), json.loads(alone.read_text())
        assert split["primitives"] == mine["primitives"] and split["success_rate"] == mine["success_rate"]


@pytest.mark.slow
def test_a_killed_process_ends_the_other_within_seconds_in_one_line(tmp_path):
    words = [*TINY_OMNI[:-3], "algo.total_steps=80000", "algo.num_chunks=1000", "devices=all", f"run_dir={tmp_path}/r"]
    procs = launch(words, timeout="10")
    first, second = procs
    deadline = time.monotonic() + 300
    seen = ""
    while not seen.startswith("steps ") and time.monotonic() < deadline:  # training has begun
        seen = first.stderr.readline()
    assert seen.startswith("steps "), seen
    os.kill(second.pid, signal.SIGKILL)
    tick = time.monotonic()
    _, err = first.communicate(timeout=60)
    assert time.monotonic() - tick < 30
    assert first.returncode == 1
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("steps ")]
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    assert "resume=true" in lines[0]


def test_several_processes_refuse_what_they_cannot_split_in_one_line(tmp_path):
    # one device of two: each process would run the whole program alone
    for code, err in finish(launch([*TINY_OMNI, f"run_dir={tmp_path}/a"])):
        assert code == 2, err[-2000:]
        assert err.strip().splitlines()[-1].startswith("error: devices=1 on 2 processes"), err[-2000:]
    # 6 envs on 4 devices
    tiny = [w for w in TINY_OMNI if not w.startswith(("algo.num_envs=", "algo.num_minibatches="))]
    words = [*tiny, "algo.num_envs=6", "algo.num_minibatches=1", "devices=all", f"run_dir={tmp_path}/b"]
    for code, err in finish(launch(words, devices_each=2)):
        assert code == 2, err[-2000:]
        assert "neither is a multiple of 4" in err.strip().splitlines()[-1], err[-2000:]


def test_a_process_that_never_joins_is_named_as_such(tmp_path):
    """Two processes announced, one started: within the timeout the one started says the others did not
    join (not that one failed or was killed), one line, exit 1."""
    (first,) = launch([*TINY_OMNI, f"run_dir={tmp_path}/r"], timeout="8", started=1)
    tick = time.monotonic()
    _, err = first.communicate(timeout=120)
    lines = [line for line in err.splitlines() if line.strip()]
    assert first.returncode == 1 and time.monotonic() - tick < 60, (first.returncode, lines[-5:])
    assert len(lines) == 1 and "not every one of the run's 2 processes joined within 8 s" in lines[0], lines
