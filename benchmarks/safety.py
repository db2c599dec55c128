"""The safety table: train on `env=panda` and the five obstacle scenes, then evaluate by the thesis' protocol.

    python benchmarks/safety.py [--envs panda panda_cuboid ...] [--algos sac td3] [--scale gpu|cpu|smoke]
                                [--set KEY=VALUE ...] [--tag NAME] [--jobs N] [--out DIR]

Each (env, algo) pair is one `python -m mjxrl.train` run (run directory under `DIR/safety_runs/`),
then `python -m mjxrl.evaluate` on it (500 configurations x 10 runs for rho_find, 1000 configurations
for rho_collide at the gpu scale). `--set` adds overrides to every training run (e.g.
env.clearance_obs=true) and `--tag` names such a variant: its rows appear as `<algo>_<tag>`.

With `--jobs N` the pairs run as N processes at once (one GPU shares them; compilation, which takes
most of a short run, proceeds in parallel on the host's cores), each with `1 / N` of the GPU memory.
Every pair writes its own part file `DIR/<name>_parts/<env>_<algo>[_<tag>].json` as soon as it is
evaluated; `<name>.json` (`"device"`, `"scenes": {env: {algo: {"rho_find", "rho_collide", ...}}}`)
merges all part files present after each pair, so a cut-off call keeps what it measured and several
invocations with the same `--name` (say, two tags) fill one table.
"""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from mjxrl import runtime  # noqa: E402

runtime.configure()  # before any JAX computation: XLA flags, matmul precision

# isort: split
from common import arguments, header, write  # noqa: E402

from mjxrl import config, driver, evaluation, papers, report  # noqa: E402

ENVS = ["panda", "panda_cuboid", "panda_pole", "panda_wall", "panda_stick", "panda_poles"]
# training overrides per scale (off-policy agents), and evaluation sizes per scale
SCALES = {
    # The CPU default (16 envs, 4 updates per step, batch 256) learned panda_cuboid in 200 k steps;
    # on the GPU twice the envs and steps keep the number of updates and double the data.
    "gpu": {
        "off": ["algo.num_envs=32", "algo.total_steps=400000", "algo.buffer_size=200000"],
        "eval": {"n_configs": 500, "repeats": 10, "safety_configs": 1000},
    },
    "cpu": {"off": [], "eval": {"n_configs": 100, "repeats": 4, "safety_configs": 200}},
    "smoke": {
        "off": ["algo.num_envs=8", "algo.total_steps=4000", "algo.num_chunks=2", "eval_episodes=8"],
        "eval": {"n_configs": 4, "repeats": 2, "safety_configs": 4},
    },
}
ROW_KEYS = ("rho_find", "rho_collide", "collide_episodes", "configs_found", "mean_jd_success", "env_steps")


def merge(name: str, out: Path, record: dict) -> Path:
    """Write `<name>.json`: `record` with the rows of every part file under `<name>_parts/` (several
    processes and invocations with the same `--name` fill one table, so it replaces what it finds)."""
    record = dict(record, scenes={})
    for part in sorted((out / f"{name}_parts").glob("*.json")):
        row = json.loads(part.read_text())
        record["scenes"].setdefault(row.pop("env"), {})[row.pop("key")] = row
    return write(name, record, out, overwrite=True)  # the parts' table, merged by design


def run_pair(env_name: str, algo: str, args, scale: dict, out: Path) -> dict:
    key = f"{algo}_{args.tag}" if args.tag else algo
    run_dir = out / "safety_runs" / f"{env_name}_{key}"
    overrides = [f"env={env_name}", f"algo={algo}", "preset=thesis", f"run_dir={run_dir}"]
    overrides += (scale["off"] if algo != "ppo" else []) + list(args.set)
    tick = time.perf_counter()
    driver.train([config.load(overrides)])
    # the safety table needs no planners (smoothness is benchmarks/planners_vs_ompl.py's and the evaluate CLI's)
    result = evaluation.evaluate_run(evaluation.EvaluateArgs(run=run_dir, planners=(), **scale["eval"]))
    report.write_evaluation(run_dir, result)
    row = {k: result[k] for k in ROW_KEYS}
    row.update(env=env_name, key=key, overrides=overrides[3:], wall_s=round(time.perf_counter() - tick, 1))
    row["thesis"] = papers.THESIS_SAFETY.get(env_name, {}).get(algo)
    parts = out / f"{args.name}_parts"
    parts.mkdir(parents=True, exist_ok=True)
    (parts / f"{env_name}_{key}.json").write_text(json.dumps(row, indent=2) + "\n")
    return row


def main() -> None:
    parser = arguments(__doc__, "safety")
    parser.add_argument("--envs", nargs="+", choices=ENVS, default=ENVS)
    parser.add_argument("--algos", nargs="+", choices=["sac", "td3", "ddpg", "ppo"], default=["sac", "td3"])
    parser.add_argument("--scale", choices=sorted(SCALES), default="gpu")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    parser.add_argument("--tag", default="", help="name of this variant of the settings (rows <algo>_<tag>)")
    parser.add_argument("--jobs", type=int, default=1, help="pairs trained at once, as separate processes")
    parser.add_argument("--time-limit", type=float, default=None, help="seconds; then running pairs are stopped")
    args = parser.parse_args()
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.tag and not args.tag.replace("-", "").isalnum():
        parser.error(f"--tag must be letters, digits and '-', got {args.tag!r}")
    scale = SCALES[args.scale]
    out = (args.out or Path(__file__).resolve().parent / "results").resolve()
    record = header(args.name)
    record.update(scale=args.scale, goal="rho_find >= 0.95 and rho_collide <= 0.02")
    pairs = [(e, a) for e in args.envs for a in args.algos]
    if args.jobs == 1 or len(pairs) == 1:
        for env_name, algo in pairs:
            try:
                row = run_pair(env_name, algo, args, scale, out)
            except config.ConfigError as e:
                parser.error(str(e))
            figures = f"rho_find {row['rho_find']:.3f}  rho_collide {row['rho_collide']:.3f}"
            print(f"{env_name:>13} {row['key']}: {figures}", flush=True)
            merge(args.name, out, record)
        print(f"wrote {out / (args.name + '.json')}")
        return
    # one process per pair, at most `jobs` at once, each logging to its run directory's side
    envvars = dict(os.environ)
    envvars.setdefault("XLA_PYTHON_CLIENT_MEM_FRACTION", f"{0.9 / args.jobs:.3f}")
    logs = out / "safety_runs"
    logs.mkdir(parents=True, exist_ok=True)
    waiting, running, failed = list(pairs), {}, []
    base = [sys.executable, __file__, "--scale", args.scale, "--out", str(out), "--name", args.name, "--jobs", "1"]
    base += (["--tag", args.tag] if args.tag else []) + (["--set", *args.set] if args.set else [])
    deadline = time.monotonic() + args.time_limit if args.time_limit else float("inf")
    while waiting or running:
        if time.monotonic() > deadline:
            for pair, (proc, log) in running.items():
                proc.kill()
                log.close()
                print(f"{pair[0]:>13} {pair[1]}: stopped at the time limit", flush=True)
            failed += list(running) + waiting
            break
        while waiting and len(running) < args.jobs:
            env_name, algo = waiting.pop(0)
            log = open(logs / f"{env_name}_{algo}{'_' + args.tag if args.tag else ''}.log", "w")
            cmd = base + ["--envs", env_name, "--algos", algo]
            running[(env_name, algo)] = (subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=envvars), log)
        time.sleep(2)
        for pair, (proc, log) in list(running.items()):
            if proc.poll() is not None:
                log.close()
                del running[pair]
                status = "done" if proc.returncode == 0 else f"failed ({proc.returncode}), see {log.name}"
                print(f"{pair[0]:>13} {pair[1]}: {status}", flush=True)
                if proc.returncode != 0:
                    failed.append(pair)
    print(f"wrote {merge(args.name, out, record)}" + (f"; {len(failed)} pairs failed" if failed else ""))


if __name__ == "__main__":
    main()
