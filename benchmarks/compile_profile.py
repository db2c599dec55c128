"""Where compilation goes: the trace, lowering and XLA compile times and the program sizes of the
pieces of a training chunk, each compiled alone, on this machine's device.

    python benchmarks/compile_profile.py [--env panda] [--algos ppo,sac] [--num-envs 64] [--out DIR]

Pieces: the physics of one control step alone (`ctrl_dt / sim_dt` MJX steps in a scan), the env's
step and reset (vmapped over `--num-envs`), a rollout step (the step and the reset of the finished
envs), each algorithm's training chunk of one iteration (its
warm-up included) and the evaluation's episode runner. Sizes are jaxpr equations, nested bodies
counted once each (a scan's body once, however many times it runs). The persistent compilation cache
is off, so every figure is a cold compile. Writes `<name>.json`.
"""

import os
import time

os.environ["MJXRL_CACHE_DIR"] = "none"  # cold compiles only

from mjxrl import runtime  # noqa: E402

runtime.configure()

# isort: split
import functools  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from common import arguments, header, write  # noqa: E402
from mujoco import mjx  # noqa: E402

from agents import rollout  # noqa: E402
from envs import episodes  # noqa: E402
from mjxrl import config, runs  # noqa: E402


def equations(closed) -> int:
    """Equations of a closed jaxpr, each nested body (scan, while, cond branch, pjit) counted once."""

    def walk(jaxpr) -> int:
        n = 0
        for eqn in jaxpr.eqns:
            n += 1
            for p in eqn.params.values():
                for q in p if isinstance(p, list | tuple) else (p,):
                    inner = getattr(q, "jaxpr", None)
                    if inner is not None:
                        n += walk(inner if hasattr(inner, "eqns") else inner.jaxpr)
        return n

    return walk(closed.jaxpr)


def profile(name: str, fn, *args) -> dict:
    tick = time.perf_counter()
    closed = jax.make_jaxpr(fn)(*args)
    trace_s = time.perf_counter() - tick
    jitted = jax.jit(fn)
    tick = time.perf_counter()
    lowered = jitted.lower(*args)
    lower_s = time.perf_counter() - tick
    tick = time.perf_counter()
    lowered.compile()
    compile_s = time.perf_counter() - tick
    row = {
        "piece": name,
        "equations": equations(closed),
        "trace_s": round(trace_s, 2),
        "lower_s": round(lower_s, 2),
        "compile_s": round(compile_s, 2),
    }
    times = f"trace {trace_s:5.1f} s  lower {lower_s:5.1f} s  compile {compile_s:5.1f} s"
    print(f"{name:28s} {row['equations']:7d} eqns  {times}")
    return row


def main() -> None:
    p = arguments(__doc__, None)
    p.add_argument("--env", default="panda")
    p.add_argument("--algos", default="ppo,sac")
    p.add_argument("--num-envs", type=int, default=64)
    args = p.parse_args()
    algos = [a for a in args.algos.split(",") if a]
    rows = []
    cfg = config.load([f"env={args.env}", f"algo={algos[0]}", f"algo.num_envs={args.num_envs}"])
    env, _ = runs.build(cfg, check=False)
    keys = jax.random.split(jax.random.PRNGKey(0), args.num_envs)
    state = jax.jit(jax.vmap(env.reset))(keys)
    substeps = getattr(env, "_substeps", None)
    if substeps is not None and hasattr(env, "sys"):

        def physics(data):
            def one(d):
                return jax.lax.scan(lambda d, _: (mjx.step(env.sys, d), None), d, None, substeps)[0]

            return jax.vmap(one)(data)

        rows.append(profile(f"physics ({substeps} mjx.step)", physics, state.pipeline_state))
    action = jnp.zeros((args.num_envs, env.action_size))
    rows.append(profile("env.step", jax.vmap(env.step), state, action))
    rows.append(profile("env.reset", jax.vmap(env.reset), keys))
    rows.append(profile("rollout step (+ auto-reset)", functools.partial(rollout.step, env), state, action, keys[0]))
    for algo in algos:
        cfg = config.load([f"env={args.env}", f"algo={algo}", f"algo.num_envs={args.num_envs}"])
        _, learner = runs.build(cfg, check=False)
        ts = jax.jit(learner.init)(jax.random.PRNGKey(0))
        rows.append(profile(f"{algo} chunk (1 iteration)", functools.partial(learner.train, iterations=1), ts))
        act = runs.Run(cfg, env, learner, ts, 0).act()
        policy = episodes.as_argument(act)

        def episode(state, act):
            return episodes.run(env, lambda obs, _: act(obs), state, keys[0], env.episode_length)[0]

        if algo == algos[0]:
            rows.append(profile("evaluation episode", episode, state, policy))
    device = jax.devices()[0]
    record = {**header("compile_profile"), "env": args.env, "num_envs": args.num_envs, "pieces": rows}
    print(write(args.name or f"compile_profile_{device.platform}", record, args.out, args.overwrite))


if __name__ == "__main__":
    main()
