"""The first command a user runs, timed as they run it: `python -m mjxrl.train env=panda algo=sac` in a
fresh process with an empty compilation cache, to the end of its final evaluation.

    python benchmarks/default_command.py [--repeats 3] [--words preset=thesis ...] [--keep DIR]

Each repeat is one process (wall seconds from its start to its exit) in a run directory of its own;
reported per repeat: the wall time, its phases (the driver's setup and compilation, training, and the
rest: imports, the evaluation, the report), the env steps trained, the training success of the last
chunk and the final evaluation's success beside the random policy's; then the median. The machine is
shared and its speed varies run to run, so the median of several repeats is the figure. `--keep DIR`
copies the first repeat's config.yaml, metrics.csv and train_eval.json into DIR (the README's
`benchmarks/results/sac_cpu_default/`). Writes `<name>.json` (default `default_command[_cpu]`).
"""

import csv
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import arguments, header, write

ROOT = Path(__file__).resolve().parents[1]
KEPT = ("config.yaml", "metrics.csv", "train_eval.json")


def once(words: list[str], where: Path) -> dict:
    cache = where / "cache"
    cache.mkdir(parents=True)
    env = {**os.environ, "MJXRL_CACHE_DIR": str(cache), "MJXRL_RATES": str(where / "rates.json")}
    run_dir = where / "run"
    command = [sys.executable, "-m", "mjxrl.train", "env=panda", "algo=sac", *words, f"run_dir={run_dir}"]
    tick = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - tick
    if done.returncode != 0:
        raise SystemExit(f"error: {' '.join(command[1:])} exited {done.returncode}: {done.stderr.strip()[-400:]}")
    result = json.loads((run_dir / "train_eval.json").read_text())
    rows = list(csv.DictReader((run_dir / "metrics.csv").open()))
    setup, train = result["setup_seconds"], result["train_seconds"]
    return {
        "seconds": round(seconds, 1),
        "setup_and_compile_s": setup,
        "train_s": train,
        "rest_s": round(seconds - setup - train, 1),  # imports, the evaluation (its compilation), the report
        "env_steps": result["env_steps"],
        "stopped_early": result.get("stopped_early"),
        "last_chunk_training_success": float(rows[-1]["success_rate"]),
        "eval_success": result["policy"]["success_rate"],
        "random_policy_success": result["random_policy"]["success_rate"],
        "run_dir": str(run_dir),
    }


def main() -> None:
    parser = arguments(__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--words", nargs="*", default=[], help="keys added to the command (the default: none)")
    parser.add_argument("--keep", type=Path, default=None, help="copy the first repeat's run files here")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    name = args.name or "default_command"
    record = header(name)
    if record["device"]["platform"] == "cpu" and not args.name:
        name = record["benchmark"] = "default_command_cpu"
    shown = " ".join(["python -m mjxrl.train env=panda algo=sac", *args.words])
    record.update(measured=shown, cache="empty (a directory of its own per repeat)", repeats=[])
    with tempfile.TemporaryDirectory(prefix="mjxrl-default-") as tmp:
        for i in range(args.repeats):
            row = once(args.words, Path(tmp) / str(i))
            print(
                f"repeat {i + 1}: {row['seconds']:.1f} s ({row['setup_and_compile_s']:.1f} setup and compile, "
                f"{row['train_s']:.1f} training, {row['rest_s']:.1f} rest), {row['env_steps']:,} steps, "
                f"training success {row['last_chunk_training_success']:.3f}, evaluation {row['eval_success']:.3f} "
                f"(random {row['random_policy_success']:.3f})",
                flush=True,
            )
            if i == 0 and args.keep is not None:
                args.keep.mkdir(parents=True, exist_ok=True)
                for f in KEPT:
                    shutil.copy(Path(row["run_dir"]) / f, args.keep / f)
            row.pop("run_dir")
            record["repeats"].append(row)
            write(name, record, args.out, args.overwrite)
    seconds = [r["seconds"] for r in record["repeats"]]
    record["median_seconds"] = statistics.median(seconds)
    record["min_success"] = {
        "training": min(r["last_chunk_training_success"] for r in record["repeats"]),
        "evaluation": min(r["eval_success"] for r in record["repeats"]),
    }
    where = write(name, record, args.out, args.overwrite)
    print(f"median {record['median_seconds']:.1f} s of {len(seconds)}; -> {where}")


if __name__ == "__main__":
    main()
