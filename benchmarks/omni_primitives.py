"""Learn the omni base's eight movement primitives, with and without payload, and evaluate them.

    python benchmarks/omni_primitives.py [--scale gpu|cpu|smoke] [--variants no_payload payload]
                                         [--set KEY=VALUE ...] [--time-limit S] [--out DIR] [--library DIR]

Each variant is one `python -m mjxrl.train env=omni_primitive algo=ppo` run over all eight
primitives (one goal-conditioned policy; the payload variant adds `PAYLOAD`), run as its own process
(the variants train at once on one GPU; `--time-limit` stops them, checkpoints are written every
chunk), then the evaluation of `python -m mjxrl.evaluate` with 100 runs a primitive (the gpu scale)
on the newest checkpoint, and the policy saved as a bundle (`mjxrl.policies`) under `--library/<variant>`
(default `mjxrl/bundles/`, where `mjxrl.primitives.load(variant)` finds it).

Writes `omni_primitives.json`: `"device"`, `"primitives"` ({name: {"dist_err_cm", "angle_err_deg",
"success_rate", ...}} of the no-payload variant), `"variants"` (every variant's table, its training
overrides, steps and seconds) and the paper's Table 1. Goal: every primitive <= 1.0 cm, <= 0.5 deg,
success 1.0, with and without payload.
"""

import os
import subprocess
import sys
import time
from pathlib import Path

from mjxrl import runtime  # noqa: E402

runtime.configure()  # before any JAX computation: XLA flags, matmul precision

# isort: split
from common import arguments, header, write  # noqa: E402

from mjxrl import evaluation, papers, policies, report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAYLOAD = ["env.payload_mass=4.0", "env.payload_x=0.10", "env.payload_y=0.05"]
VARIANTS = {"no_payload": [], "payload": PAYLOAD}
# The task as trained: the paper's 10 actions of 1 s and its reward (c = 0.25) plus a narrow term for
# the last centimetres, and start offsets of up to 2 cm / 1.1 deg so the policies also start off-centre
# (as they do in navigation).
TASK = ["env.precision_c=0.03", "env.start_noise=0.02"]
SCALES = {
    "gpu": {
        "train": [
            "algo.num_envs=2048",
            "algo.unroll_length=10",
            "algo.num_minibatches=8",
            "algo.update_epochs=4",
            "algo.total_steps=16000000",
            "algo.num_chunks=20",
            "algo.discount=0.97",
            "eval_episodes=1024",
        ],
        "runs": 100,
    },
    "cpu": {
        "train": [
            "algo.num_envs=128",
            "algo.unroll_length=10",
            "algo.num_minibatches=4",
            "algo.update_epochs=8",
            "algo.total_steps=300000",
            "algo.num_chunks=10",
            "algo.discount=0.97",
            "eval_episodes=64",
        ],
        "runs": 100,
    },
    "smoke": {
        "train": [
            "algo.num_envs=8",
            "algo.unroll_length=10",
            "algo.num_minibatches=2",
            "algo.update_epochs=1",
            "algo.total_steps=160",
            "algo.num_chunks=2",
            "eval_episodes=8",
        ],
        "runs": 4,
    },
}


def evaluate_variant(variant: str, runs: int, out: Path, library: Path, train_s: float) -> dict:
    """Evaluate one trained variant (its newest checkpoint) and save its policy bundle."""
    run_dir = out / "omni_runs" / variant
    result = evaluation.evaluate_run(evaluation.EvaluateArgs(run=run_dir, runs=runs, planners=()))
    report.write_evaluation(run_dir, result)
    policies.save(run_dir, library / variant)
    return {
        "env_steps": result["env_steps"],
        "train_seconds": round(train_s, 1),
        "success_rate": result["success_rate"],
        "primitives": result["primitives"],
    }


def main() -> None:
    parser = arguments(__doc__, None)
    parser.add_argument("--scale", choices=sorted(SCALES), default="gpu")
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    parser.add_argument("--library", type=Path, default=ROOT / "mjxrl" / "bundles")
    parser.add_argument(
        "--time-limit",
        type=float,
        default=None,
        help="seconds of training; then the runs are stopped and their newest checkpoints evaluated",
    )
    args = parser.parse_args()
    scale = SCALES[args.scale]
    out = (args.out or Path(__file__).resolve().parent / "results").resolve()
    library = args.library.resolve()

    # the variants train at once, one process each, sharing the GPU
    env = dict(os.environ)
    env.setdefault("XLA_PYTHON_CLIENT_MEM_FRACTION", f"{0.8 / len(args.variants):.3f}")
    logs = out / "omni_runs"
    logs.mkdir(parents=True, exist_ok=True)
    procs, overrides = {}, {}
    tick = time.monotonic()
    for variant in args.variants:
        overrides[variant] = TASK + scale["train"] + VARIANTS[variant] + list(args.set)
        cmd = [
            sys.executable,
            "-m",
            "mjxrl.train",
            "env=omni_primitive",
            "algo=ppo",
            "checkpoint_every=1",
            f"run_dir={logs / variant}",
            *overrides[variant],
        ]
        log = open(logs / f"{variant}.log", "w")
        procs[variant] = (subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=ROOT), log)
    deadline = tick + args.time_limit if args.time_limit else float("inf")
    seconds = {}
    while any(p.poll() is None for p, _ in procs.values()):
        for variant, (proc, _) in procs.items():
            if proc.poll() is not None and variant not in seconds:
                seconds[variant] = time.monotonic() - tick
        if time.monotonic() > deadline:
            for variant, (proc, _) in procs.items():
                if proc.poll() is None:
                    proc.terminate()
                    print(f"{variant}: stopped at the time limit; its newest checkpoint is evaluated", flush=True)
            break
        time.sleep(1.0)
    for variant, (proc, log) in procs.items():
        proc.wait()
        log.close()
        seconds.setdefault(variant, time.monotonic() - tick)
    record = header("omni_primitives")
    record.update(scale=args.scale, goal="every primitive <= 1.0 cm, <= 0.5 deg, success 1.0, with and without payload")
    variants = {}
    for variant in args.variants:
        try:
            row = evaluate_variant(variant, scale["runs"], out, library, seconds[variant])
        except Exception as e:  # no checkpoint (it died before the first), or a broken run
            tail = (logs / f"{variant}.log").read_text().splitlines()[-10:]
            print(f"{variant}: not evaluated ({e}); its log ends:\n" + "\n".join(tail), flush=True)
            continue
        row["overrides"] = overrides[variant]
        row["finished"] = procs[variant][0].returncode == 0
        variants[variant] = row
        print(
            f"{variant}: success {row['success_rate']:.3f} after {row['env_steps']:,} steps "
            f"({row['train_seconds']:.0f} s)",
            flush=True,
        )
        for name, r in row["primitives"].items():
            print(
                f"  {name:>14}: {r['dist_err_cm']:.2f} cm  {r['angle_err_deg']:.2f} deg  {r['successes']}/{r['runs']}",
                flush=True,
            )
    record["variants"] = variants
    if "no_payload" in variants:
        record["primitives"] = variants["no_payload"]["primitives"]
    record["paper_table1"] = {
        k: dict(zip(("dist_err_cm", "angle_err_deg", "successes", "runs"), v, strict=True))
        for k, v in papers.NAVIGATION_TABLE1.items()
    }
    tables = [v["primitives"][k] for v in variants.values() for k in v["primitives"]]
    record["goal_met"] = (
        bool(tables)
        and len(variants) == len(args.variants)
        and all(r["dist_err_cm"] <= 1.0 and r["angle_err_deg"] <= 0.5 and r["success_rate"] == 1.0 for r in tables)
    )
    print(f"wrote {write('omni_primitives' if args.scale == 'gpu' else f'omni_primitives_{args.scale}', record, out)}")


if __name__ == "__main__":
    main()
