"""What XLA's optimisation settings cost and buy on this device: one program (a 200-step random-action
rollout of the Panda reach env, 16 envs, reset included) compiled cold and run under each setting, each
in a process of its own (XLA reads its flags once a process).

    python benchmarks/compile_levels.py [--settings default O1 O0 most] [--steps 200] [--envs 16]

Settings: `default` (as the commands run), `O1` / `O0` (`--xla_backend_optimization_level`), `most`
(`JAX_DISABLE_MOST_OPTIMIZATIONS=1`: level 0 and LLVM's expensive passes off, the test suite's setting,
tests/conftest.py). Reported per setting: compile seconds, the best of three warm runs, and the rollout's
summed reward against the default's (the settings change speed; results at most in the last bits). Writes
`<name>.json` (default `compile_levels[_cpu]`).
"""

import argparse
import json
import os
import subprocess
import sys

SETTINGS = {
    "default": {},
    "O1": {"XLA_FLAGS": "--xla_backend_optimization_level=1"},
    "O0": {"XLA_FLAGS": "--xla_backend_optimization_level=0"},
    "most": {"JAX_DISABLE_MOST_OPTIMIZATIONS": "1"},
    # single XLA CPU settings that keep the optimisation level
    "llvm_cheap": {"XLA_FLAGS": "--xla_llvm_disable_expensive_passes=true"},
    "split1": {"XLA_FLAGS": "--xla_cpu_parallel_codegen_split_count=1"},
    "split2": {"XLA_FLAGS": "--xla_cpu_parallel_codegen_split_count=2"},
    "split8": {"XLA_FLAGS": "--xla_cpu_parallel_codegen_split_count=8"},
}


def measure(steps: int, envs: int) -> dict:
    """In this process: compile and run the rollout once a setting (the caller's environment)."""
    os.environ["MJXRL_CACHE_DIR"] = "none"  # cold compiles only
    from mjxrl import runtime

    runtime.configure()
    import jax
    from common import time_compiled

    from envs.panda.reach import PandaReach, ReachConfig

    env = PandaReach(ReachConfig())

    def rollout(key):
        state = jax.vmap(env.reset)(jax.random.split(key, envs))

        def body(s, k):
            s = jax.vmap(env.step)(s, jax.random.uniform(k, (envs, 7), minval=-1, maxval=1))
            return s, s.reward.sum()

        return jax.lax.scan(body, state, jax.random.split(key, steps))[1].sum()

    compile_s, run_s, total = time_compiled(rollout, jax.random.PRNGKey(0))
    return {"compile_s": round(compile_s, 2), "run_s": round(run_s, 4), "reward_sum": float(total)}


def main() -> None:
    from common import arguments, header, write

    parser = arguments(__doc__)
    parser.add_argument("--settings", nargs="+", choices=list(SETTINGS), default=list(SETTINGS))
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.steps < 1 or args.envs < 1:
        parser.error("--steps and --envs must be >= 1")
    if args.child:
        print(json.dumps(measure(args.steps, args.envs)))
        return
    from mjxrl import runtime

    runtime.configure()
    name = args.name or "compile_levels"
    record = header(name)
    if record["device"]["platform"] == "cpu" and not args.name:
        name = record["benchmark"] = "compile_levels_cpu"
    record.update(program=f"{args.steps}-step rollout of panda, {args.envs} envs, reset included", settings={})
    for setting in args.settings:
        environ = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_DISABLE_MOST_OPTIMIZATIONS")}
        environ.update(SETTINGS[setting])
        command = [sys.executable, __file__, "--child", "--steps", str(args.steps), "--envs", str(args.envs)]
        done = subprocess.run(command, env=environ, capture_output=True, text=True, check=True)
        row = json.loads(done.stdout.strip().splitlines()[-1])
        record["settings"][setting] = {**SETTINGS[setting], **row}
        print(f"{setting:>8}: compile {row['compile_s']:6.2f} s  run {row['run_s'] * 1e3:8.1f} ms", flush=True)
        write(name, record, args.out, args.overwrite)
    base = record["settings"].get("default")
    if base:
        for row in record["settings"].values():
            row["compile_over_default"] = round(row["compile_s"] / base["compile_s"], 3)
            row["run_over_default"] = round(row["run_s"] / base["run_s"], 3)
            row["reward_sum_off_default"] = abs(row["reward_sum"] - base["reward_sum"])
    print(f"-> {write(name, record, args.out, args.overwrite)}")


if __name__ == "__main__":
    main()
