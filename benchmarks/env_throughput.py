"""Env steps/s of the Panda reach env against raw `mjx.step` of the same model, same run, same device.

    python benchmarks/env_throughput.py [--num-envs 1024 4096 16384] [--steps 100] [--out DIR]

One env step is `ctrl_dt / sim_dt` physics steps (5 by default) plus the task: command clipping,
forward kinematics, rewards, path metrics, observation, and the auto-reset of finished episodes
with fresh random states, as training runs it. The peer is a `lax.scan` of the same number of
plain `mjx.step`s of the same model with a constant random control, vmapped over the same batch.
overhead = env time / raw time - 1 (goal: <= 0.25).
"""

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from common import arguments, header, time_compiled, write  # noqa: E402
from mujoco import mjx  # noqa: E402

from mjxrl import runtime  # noqa: E402

runtime.configure()  # before any JAX computation: XLA flags, matmul precision
from agents import rollout  # noqa: E402
from envs.panda.reach import PandaReach, ReachConfig  # noqa: E402


def env_loop(env: PandaReach, steps: int):
    def run(state, key):
        def body(state, key):
            key_act, key_reset = jax.random.split(key)
            action = jax.random.uniform(key_act, (state.obs.shape[0], env.action_size), minval=-1.0, maxval=1.0)
            state, transition = rollout.step(env, state, action, key_reset)
            return state, jnp.sum(transition.reward)

        state, rewards = jax.lax.scan(body, state, jax.random.split(key, steps))
        return state, rewards.sum()

    return run


def raw_loop(env: PandaReach, steps: int):
    model = env.sys  # closed over, as the env does
    substeps = int(round(env.config.ctrl_dt / env.config.sim_dt))

    def run(data, key):
        def body(data, key):
            ctrl = jax.random.uniform(key, data.ctrl.shape, minval=-0.4, maxval=0.4)
            data = data.replace(ctrl=ctrl)

            def physics(d, _):
                return jax.vmap(lambda x: mjx.step(model, x))(d), None

            data, _ = jax.lax.scan(physics, data, None, length=substeps)
            return data, jnp.sum(data.qpos)

        data, sums = jax.lax.scan(body, data, jax.random.split(key, steps))
        return data, sums.sum()

    return run


def measure(num_envs: int, steps: int, repeats: int) -> dict:
    env = PandaReach(ReachConfig())
    key = jax.random.PRNGKey(0)
    state = rollout.reset(env, key, num_envs)
    env_compile, env_s, _ = time_compiled(env_loop(env, steps), state, key, repeats=repeats)
    raw_compile, raw_s, _ = time_compiled(raw_loop(env, steps), state.pipeline_state, key, repeats=repeats)
    env_rate, raw_rate = num_envs * steps / env_s, num_envs * steps / raw_s
    return {
        "num_envs": num_envs,
        "steps": steps,
        "substeps": int(round(env.config.ctrl_dt / env.config.sim_dt)),
        "env_steps_per_s": env_rate,
        "raw_env_steps_per_s": raw_rate,
        "raw_physics_steps_per_s": raw_rate * int(round(env.config.ctrl_dt / env.config.sim_dt)),
        "overhead": env_s / raw_s - 1.0,
        "env_compile_s": env_compile,
        "raw_compile_s": raw_compile,
    }


def main() -> None:
    parser = arguments(__doc__, "env_throughput")
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1024, 4096, 16384])
    parser.add_argument("--steps", type=int, default=100, help="env steps per timed call")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if min(args.num_envs) <= 0 or args.steps <= 0 or args.repeats <= 0:
        parser.error("--num-envs, --steps and --repeats must be positive")
    record = header(args.name)
    record["goal"] = "overhead <= 0.25 over raw mjx.step"
    record["results"] = []
    for n in args.num_envs:
        row = measure(n, args.steps, args.repeats)
        record["results"].append(row)
        print(
            f"{n:>6} envs: env {row['env_steps_per_s']:>12,.0f} steps/s  raw {row['raw_env_steps_per_s']:>12,.0f}"
            f"  overhead {row['overhead']:+.1%}",
            flush=True,
        )
        write(args.name, record, args.out, args.overwrite)  # after every size: a timeout keeps what was measured
    print(f"wrote {write(args.name, record, args.out, args.overwrite)}")


if __name__ == "__main__":
    main()
