"""Training throughput of one run over two processes against the same run in one process, on this machine.

    python benchmarks/multiprocess_throughput.py [--num-envs 128] [--steps 64000] [--chunks 8]
        [--runs DIR] [--out DIR] [--name multiprocess_throughput_cpu]

The same PPO run on `env=omni_primitive` (the README's several-host recipe, on localhost): one process
on one device (`devices=1`); one process on two host devices (`devices=all` with
`--xla_force_host_platform_device_count=2`); two processes of one device each (`MJXRL_DISTRIBUTED=1`,
`devices=all`, gloo collectives). Rates are env steps/s of the training chunks as `metrics.csv`
records them (compilation apart), the median over the chunks after the first. On one machine the
processes share its cores, so the ratio measures the overhead of the distributed runtime, not scaling;
scaling needs a machine of several GPUs.
"""

import csv
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mjxrl import runtime  # noqa: E402

runtime.configure()

# isort: split
import numpy as np  # noqa: E402
from common import arguments, header, write  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def rate(run_dir: Path) -> float:
    with (run_dir / "metrics.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    return float(np.median([float(r["steps_per_second"]) for r in rows[1:]]))


def run(words: list[str], run_dir: Path, processes: int = 1, devices_each: int = 1) -> dict:
    port = socket.socket()
    port.bind(("127.0.0.1", 0))
    address = f"127.0.0.1:{port.getsockname()[1]}"
    port.close()
    tick = time.perf_counter()
    procs = []
    for i in range(processes):
        env = {**os.environ, "XLA_FLAGS": f"--xla_force_host_platform_device_count={devices_each}"}
        if processes > 1:
            env |= {
                "MJXRL_DISTRIBUTED": "1",
                "JAX_COORDINATOR_ADDRESS": address,
                "JAX_NUM_PROCESSES": str(processes),
                "JAX_PROCESS_ID": str(i),
            }
        command = [sys.executable, "-m", "mjxrl.train", *words, f"run_dir={run_dir}"]
        procs.append(subprocess.Popen(command, cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True))
    for p in procs:
        _, err = p.communicate()
        if p.returncode:
            sys.exit(f"{' '.join(command)} failed:\n{err[-2000:]}")
    return {
        "processes": processes,
        "devices_per_process": devices_each,
        "steps_per_second": round(rate(run_dir), 1),
        "wall_seconds": round(time.perf_counter() - tick, 1),
    }


def main() -> None:
    p = arguments(__doc__, "multiprocess_throughput_cpu")
    p.add_argument("--num-envs", type=int, default=128)
    p.add_argument("--steps", type=int, default=64_000)
    p.add_argument("--chunks", type=int, default=8)
    p.add_argument("--runs", type=Path, default=None, help="where the runs go (default: a temporary directory)")
    args = p.parse_args()
    words = ["env=omni_primitive", "algo=ppo", f"algo.num_envs={args.num_envs}", "algo.unroll_length=10"]
    words += ["algo.num_minibatches=4", f"algo.total_steps={args.steps}", f"algo.num_chunks={args.chunks}"]
    words += ["eval_episodes=8", "devices=all"]
    root = args.runs or Path(tempfile.mkdtemp(prefix="mjxrl-multiprocess-"))
    record = {**header("multiprocess_throughput"), "train": words, "cores": os.cpu_count(), "runs": {}}
    cases = {"one_process": (1, 1), "one_process_two_devices": (1, 2), "two_processes": (2, 1)}
    for name, (processes, devices) in cases.items():
        record["runs"][name] = run(words, root / name, processes, devices)
        print(name, record["runs"][name], flush=True)
    base = record["runs"]["one_process"]["steps_per_second"]
    record["ratio_two_processes"] = round(record["runs"]["two_processes"]["steps_per_second"] / base, 3)
    record["ratio_one_process_two_devices"] = round(
        record["runs"]["one_process_two_devices"]["steps_per_second"] / base, 3
    )
    print(write(args.name, record, args.out, args.overwrite))


if __name__ == "__main__":
    main()
