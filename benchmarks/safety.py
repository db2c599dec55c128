"""The safety table: train on `env=panda` and the five obstacle scenes, then evaluate by the thesis' protocol.

    python benchmarks/safety.py [--envs panda panda_cuboid ...] [--algos sac td3] [--scale gpu|cpu|smoke]
                                [--set KEY=VALUE ...] [--out DIR]

Each (env, algo) pair is one `python -m mjxrl.train` run (in this process, run directory under
`DIR/safety_runs/`), then `python -m mjxrl.evaluate` on it (500 configurations x 10 runs for
rho_find, 1000 configurations for rho_collide at the gpu scale). Writes `safety.json` with `"device"`
and `"scenes": {env: {algo: {"rho_find": x, "rho_collide": y, ...}}}` after every pair, so a cut-off
call keeps what it measured. `--set` adds overrides to every training run (e.g. env.collision_reward=-10).
"""

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import header, write  # noqa: E402

from mjxrl import config, evaluate, train  # noqa: E402

ENVS = ["panda", "panda_cuboid", "panda_pole", "panda_wall", "panda_stick", "panda_poles"]
# training overrides per scale and algorithm; evaluation sizes per scale
SCALES = {
    "gpu": {
        "off": ["algo.num_envs=64", "algo.batch_size=512", "algo.grad_updates_per_step=8", "algo.total_steps=1000000"],
        "eval": {"n_configs": 500, "repeats": 10, "safety_configs": 1000},
    },
    "cpu": {"off": [], "eval": {"n_configs": 100, "repeats": 4, "safety_configs": 200}},
    "smoke": {
        "off": ["algo.num_envs=8", "algo.total_steps=4000", "algo.num_chunks=2"],
        "eval": {"n_configs": 4, "repeats": 2, "safety_configs": 4},
    },
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", choices=ENVS, default=ENVS)
    parser.add_argument("--algos", nargs="+", choices=["sac", "td3", "ddpg", "ppo"], default=["sac", "td3"])
    parser.add_argument("--scale", choices=sorted(SCALES), default="gpu")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--name", default="safety")
    args = parser.parse_args()
    scale = SCALES[args.scale]
    out = args.out or Path(__file__).resolve().parent / "results"
    record = header(args.name)
    record.update(scale=args.scale, overrides=args.set, scenes={}, goal="rho_find >= 0.95 and rho_collide <= 0.02")
    for env_name in args.envs:
        for algo in args.algos:
            run_dir = out / "safety_runs" / f"{env_name}_{algo}"
            overrides = [f"env={env_name}", f"algo={algo}", f"hydra.run.dir={run_dir}"]
            overrides += (scale["off"] if algo != "ppo" else []) + list(args.set)
            tick = time.perf_counter()
            try:
                cfg = config.load(overrides)
                env, learner = train.build(cfg)
                train.run(cfg, env, learner)
                result = evaluate.evaluate_run({**evaluate.DEFAULTS, **scale["eval"], "run": run_dir})
            except config.ConfigError as e:
                parser.error(str(e))
            (run_dir / "evaluation.md").write_text(evaluate.markdown(result))
            keys = ("rho_find", "rho_collide", "collide_episodes", "mean_jd_success", "env_steps")
            row = {k: result[k] for k in keys}
            row["wall_s"] = time.perf_counter() - tick
            row["thesis"] = evaluate.THESIS.get(env_name, {}).get(algo)
            record["scenes"].setdefault(env_name, {})[algo] = row
            figures = f"rho_find {row['rho_find']:.3f}  rho_collide {row['rho_collide']:.3f}"
            print(f"{env_name:>13} {algo}: {figures}", flush=True)
            write(args.name, record, out)
    print(f"wrote {write(args.name, record, out)}")


if __name__ == "__main__":
    main()
