"""What the long commands cost on this machine: `python -m mjxrl.evaluate` at its defaults on a Panda SAC
run and `python -m mjxrl.plan panda n=256`, each as a user starts it, its memory (the process' resident
set, sampled every 0.5 s) and seconds, the estimate it printed before it started, and how often its
progress lines came.

    python benchmarks/command_cost.py --run DIR          # a trained Panda run (else one is trained, ~3 min)
    python benchmarks/command_cost.py --out benchmarks/results --name command_cost_cpu

The commands keep their measured rates in a file of this benchmark's own (`MJXRL_RATES`) and compile
into an empty cache (`MJXRL_CACHE_DIR`): what a first run on this machine sees.
"""

import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil
from common import arguments, header, write

ROOT = Path(__file__).resolve().parents[1]


def measure(words: list[str], env: dict) -> dict:
    """Run `python -m WORDS`: seconds, peak resident memory (GiB), the first stderr line, the gaps
    between stderr lines once the progress has begun, the last stdout line."""
    tick = time.perf_counter()
    child = subprocess.Popen(
        [sys.executable, "-m", *words], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    proc, peak, lines, out = psutil.Process(child.pid), [0], [], []

    def sample():
        while child.poll() is None:
            try:
                peak[0] = max(peak[0], proc.memory_info().rss)
            except psutil.Error:
                pass
            time.sleep(0.5)

    def read_out():
        out.extend(child.stdout)

    threads = [threading.Thread(target=sample, daemon=True), threading.Thread(target=read_out, daemon=True)]
    for t in threads:
        t.start()
    for line in child.stderr:
        lines.append((time.perf_counter() - tick, line.rstrip()))
        print(f"  [{lines[-1][0]:6.1f} s] {lines[-1][1]}", flush=True)
    child.wait()
    for t in threads:
        t.join(timeout=5)
    stages = [t for t, line in lines if line.startswith("  ")]
    gaps = [b - a for a, b in zip(stages, stages[1:], strict=False)]
    estimate = re.search(r"about ([\d.]+) (s|min|h) \(", lines[0][1] if lines else "")
    unit = {"s": 1, "min": 60, "h": 3600}
    return {
        "command": "python -m " + " ".join(words),
        "exit": child.returncode,
        "seconds": round(time.perf_counter() - tick, 1),
        "peak_rss_gib": round(peak[0] / 2**30, 2),
        "said_first": lines[0][1] if lines else None,
        "estimated_seconds": float(estimate[1]) * unit[estimate[2]] if estimate else None,
        "progress_lines": len(stages),
        "longest_gap_between_progress_lines_s": round(max(gaps), 1) if gaps else None,
        "last_stdout": out[-1].strip() if out else None,
    }


def main() -> None:
    p = arguments(__doc__, "command_cost")
    p.add_argument("--run", type=Path, help="a trained Panda run directory (default: train one, 20 k steps)")
    args = p.parse_args()
    scratch = Path(tempfile.mkdtemp(prefix="mjxrl-cost-"))
    # a first run on this machine: no rates kept, an empty compilation cache
    env = {**os.environ, "MJXRL_RATES": str(scratch / "rates.json"), "MJXRL_CACHE_DIR": str(scratch / "xla")}
    env["PYTHONPATH"] = str(ROOT)
    run = args.run
    if run is None:
        run = scratch / "run"
        words = ["mjxrl.train", "env=panda", "algo=sac", "algo.total_steps=20000", f"run_dir={run}"]
        subprocess.run([sys.executable, "-m", *words], cwd=ROOT, env=env, check=True)
    record = header("command_cost")
    record["run"] = str(run)
    record["evaluate"] = measure(["mjxrl.evaluate", f"run={run}", f"out={scratch / 'evaluation.json'}"], env)
    record["plan_panda"] = measure(["mjxrl.plan", "panda", "n=256"], env)
    write(args.name, record, args.out, args.overwrite)


if __name__ == "__main__":
    main()
