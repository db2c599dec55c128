"""The 25 cm primitives' limit cycle, studied on the CPU: the four 25 cm moves trained alone (128 envs)
under each declared fix of PPO's exploration, each policy evaluated and traced.

    python benchmarks/primitive_study.py [--variants base,bound,state_std,explore] [--steps 300000]
        [--runs runs/primitive_study] [--out DIR] [--name primitive_study_cpu]

A variant is a set of `algo.*` keys on the primitives table's CPU settings (`mjxrl/paper_tables/
primitives.yaml`, the `no_payload` row) with `env.primitives` the four 25 cm moves. Each trains into
`RUNS/<variant>` with `resume=true`, so a second call continues or skips what is done. Per variant the
JSON holds the final evaluation (64 episodes, start offsets as trained), the training time, and the
trace of every primitive from its nominal start (`primitive_trace.trace`): the unclipped policy
means and the distance to the goal after each 1 s action, and `last_two_cm`, the larger distance
to the goal of the last two steps (an undamped cycle keeps it at its full swing, a policy that settles
brings it under 2 cm). About 6 min a variant on two cores.
"""

import json
import subprocess
import sys
import time
from pathlib import Path

from mjxrl import runtime  # noqa: E402

runtime.configure()

# isort: split
import numpy as np  # noqa: E402
from common import arguments, header, write  # noqa: E402
from primitive_trace import trace  # noqa: E402

from mjxrl import policies  # noqa: E402
from robots.omni import PRIMITIVES  # noqa: E402

MOVES = ["forward_25cm", "backward_25cm", "right_25cm", "left_25cm"]
TRAIN = [  # the primitives table's cpu scale and its no_payload row, the 25 cm moves alone
    "env=omni_primitive",
    "algo=ppo",
    f"env.primitives={','.join(MOVES)}",
    "env.precision_c=0.03",
    "env.start_noise=0.02",
    "algo.num_envs=128",
    "algo.unroll_length=10",
    "algo.num_minibatches=4",
    "algo.update_epochs=8",
    "algo.desired_kl=0.01",
    "algo.discount=0.97",
    "algo.num_chunks=10",
    "eval_episodes=64",
]
VARIANTS = {
    "base": [],  # as the GPU table trained: one noise vector for every state
    "bound": ["algo.bound_coef=0.01"],  # the mean held within [-1.1, 1.1] (rl_games' bounds loss)
    "state_std": ["algo.state_dependent_std=true"],  # the noise a function of the observation
    "explore": ["algo.state_dependent_std=true", "algo.entropy_coef=0.001", "algo.bound_coef=0.01"],
}


def _summary(t: dict, distances: list[float]) -> dict:
    """One traced move as the study's JSON keeps it."""
    return {
        "dist_err_cm": t["dist_err_cm"],
        "angle_err_deg": t["angle_err_deg"],
        "max_abs_mean": t["max_abs_mean"],
        "last_two_cm": max(distances[-2:]),
        "distance_to_goal_cm": distances,
        "means": [s["mean"] for s in t["steps"]],
    }


def distances_cm(record: dict, name: str) -> list[float]:
    """The distance to the goal after each step of a traced primitive."""
    goal = np.array(PRIMITIVES[name])
    return [round(float(np.linalg.norm(np.array(s["pose"][:2]) - goal)) * 100, 2) for s in record["steps"]]


def main() -> None:
    p = arguments(__doc__, "primitive_study_cpu")
    p.add_argument("--variants", default=",".join(VARIANTS))
    p.add_argument("--steps", type=int, default=300_000)
    p.add_argument("--runs", type=Path, default=Path("runs") / "primitive_study")
    args = p.parse_args()
    names = [v for v in args.variants.split(",") if v]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown or not names:
        p.error(f"--variants: unknown {unknown or 'none'}; known: {', '.join(VARIANTS)}")
    record = {**header("primitive_study"), "train": TRAIN + [f"algo.total_steps={args.steps}"], "variants": {}}
    for name in names:
        run_dir = args.runs / name
        keys = [*TRAIN, f"algo.total_steps={args.steps}", *VARIANTS[name], f"run_dir={run_dir}", "resume=true"]
        tick = time.perf_counter()
        if not (run_dir / "train_eval.json").is_file():
            run_dir.mkdir(parents=True, exist_ok=True)  # resume=true starts a first run in an empty directory
            print(f"== {name}: python -m mjxrl.train {' '.join(keys)}", flush=True)
            subprocess.run([sys.executable, "-m", "mjxrl.train", *keys], check=True)
        result = json.loads((run_dir / "train_eval.json").read_text())
        bundle = policies.save(run_dir, run_dir / "bundle")
        traced = trace(bundle, MOVES, quiet=True)["primitives"]
        policy = result["policy"]
        record["variants"][name] = {
            "keys": VARIANTS[name],
            "run_dir": str(run_dir),
            "env_steps": result["env_steps"],
            "train_seconds": result["train_seconds"],
            "setup_seconds": result["setup_seconds"],
            "wall_seconds_this_call": round(time.perf_counter() - tick, 1),
            "success_rate": policy["success_rate"],
            "mean_dist_err_cm": round(policy["mean_dist_err"] * 100, 3),
            "mean_angle_err_deg": round(float(np.rad2deg(policy["mean_angle_err"])), 3),
            "trace": {move: _summary(t, distances_cm(t, move)) for move, t in traced.items()},
        }
        v = record["variants"][name]
        cycle = max(t["last_two_cm"] for t in v["trace"].values())
        print(
            f"{name:10s} success {v['success_rate']:.3f}  {v['mean_dist_err_cm']:.2f} cm  "
            f"{v['mean_angle_err_deg']:.2f} deg  max |mean| "
            f"{max(t['max_abs_mean'] for t in v['trace'].values()):.2f}  last two steps within {cycle:.1f} cm",
            flush=True,
        )
        write(args.name, record, args.out, args.overwrite)
    print(write(args.name, record, args.out, args.overwrite))


if __name__ == "__main__":
    main()
