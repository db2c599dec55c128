"""Training speed on the Panda reach env: our PPO/SAC/TD3/DDPG against brax's PPO and SAC trainers.

    python benchmarks/train_throughput.py [--only ppo sac td3 ddpg brax_ppo brax_sac] [--scale SCALE]

Identical work for each pair: the same env (max_speed 0.2, reward joint), the same number of parallel
envs, the same network sizes (2 x 256 relu), the same update-to-data ratio and batch sizes. Reported
per trainer: env steps/s of training with compilation apart (ours: chunks after compilation; brax:
its own `training/sps` of the last epoch, which excludes its first, compiling, epoch), the compile
time, and the wall time from the start (compilation included) to a success rate of 0.9 and of 0.99
(ours: the training episodes of a chunk; brax: its evaluation episodes). Writes
`train_throughput.json` with `"ratios"`: ours over brax for env steps/s (a figure above 1 is ours
faster), and for the time to 0.9 and to 0.99 (below 1 is ours sooner). Scales: SCALES below.
"""

import functools
import json
import time
from pathlib import Path

import jax  # noqa: E402
import numpy as np  # noqa: E402
from common import arguments, header, write  # noqa: E402

from mjxrl import runtime  # noqa: E402

runtime.configure()  # before any JAX computation: XLA flags, matmul precision
from agents import ppo, sac, td3  # noqa: E402
from envs.episodes import evaluate  # noqa: E402
from envs.panda.reach import PandaReach, ReachConfig  # noqa: E402
from mjxrl import brax_compat  # noqa: E402

THRESHOLDS = (0.9, 0.99)
HIDDEN = (256, 256)

SCALES = {
    # (PPO: envs, unroll, minibatches, epochs, steps), (off-policy: envs, batch, updates/step, steps), chunks
    "gpu": {"ppo": (2048, 32, 4, 4, 30_000_000), "off": (512, 1024, 16, 3_000_000), "chunks": 60},
    # the same settings with a third of the budget, for one call of limited device time
    "gpu_short": {"ppo": (2048, 32, 4, 4, 10_000_000), "off": (512, 1024, 16, 1_000_000), "chunks": 30},
    # small batches, many updates per env step: the fastest way to a solved task on one GPU
    "gpu_solve": {"ppo": (2048, 32, 4, 4, 10_000_000), "off": (64, 512, 8, 400_000), "chunks": 20},
    "cpu": {"ppo": (64, 32, 4, 4, 200_000), "off": (16, 128, 2, 20_000), "chunks": 10},
    # to a solved task on two CPU cores: the default command's sizes (64 envs, 4 updates a step of all
    # envs), progress shaping for both trainers (`env.shaping=10`, the same env object)
    "cpu_solve": {
        "ppo": (64, 32, 4, 4, 1_500_000),
        "off": (64, 256, 4, 150_000),
        "chunks": 15,
        "env": {"shaping": 10.0},
    },
    "smoke": {"ppo": (16, 8, 2, 1, 2_048), "off": (8, 32, 1, 1_600), "chunks": 2},  # does it run at all
}


def _first_time(curve: list[dict], threshold: float) -> float | None:
    for point in curve:
        if point["success"] is not None and point["success"] >= threshold:
            return point["wall_s"]
    return None


def _final_eval(env, policy, n=256) -> float:
    episodes = jax.jit(lambda k: evaluate(env, policy, k, n))(jax.random.PRNGKey(1_000_003))
    return float(np.mean(episodes["success"]))


def run_ours(name: str, learner, env) -> dict:
    start = time.perf_counter()
    state = jax.block_until_ready(jax.jit(learner.init)(jax.random.PRNGKey(0)))
    init_s = time.perf_counter() - start
    tick = time.perf_counter()
    chunk = jax.jit(functools.partial(learner.train, iterations=learner.chunk_iterations)).lower(state).compile()
    compile_s = time.perf_counter() - tick
    curve, train_s = [], 0.0
    for _ in range(learner.num_chunks):
        tick = time.perf_counter()
        state, metrics = chunk(state)
        success = float(jax.device_get(metrics["episode"]["success"]))  # NaN where no episode ended
        train_s += time.perf_counter() - tick
        steps = int(jax.device_get(state.env_steps))
        success = success if np.isfinite(success) else None
        curve.append({"env_steps": steps, "wall_s": time.perf_counter() - start, "success": success})
    trained = learner.iterations * learner.steps_per_iteration
    final = _final_eval(env, lambda obs, _: learner.policy(state, obs))
    return {
        "trainer": f"mjxrl {name}",
        "env_steps": trained,
        "env_steps_per_s": trained / train_s,
        "compile_s": compile_s,
        "init_s": init_s,  # the reset (the off-policy warm-up runs in the first chunk)
        "total_s": time.perf_counter() - start,
        "time_to": {str(t): _first_time(curve, t) for t in THRESHOLDS},
        "final_eval_success": final,
        "curve": curve,
    }


def run_brax(name: str, env, scale: dict) -> dict:
    import flax.linen as nn

    brax_compat.install()
    curve = []
    start = time.perf_counter()

    def progress(step, metrics):
        success = metrics.get("eval/episode_success")
        curve.append(
            {
                "env_steps": int(step),
                "wall_s": time.perf_counter() - start,
                "success": None if success is None else float(success),
                "sps": float(metrics.get("training/sps", np.nan)),
            }
        )

    common = dict(
        environment=env,
        episode_length=env.episode_length,
        num_evals=scale["chunks"] + 1,
        num_eval_envs=256,
        learning_rate=3e-4,
        discounting=0.99,
        normalize_observations=True,
        seed=0,
        progress_fn=progress,
    )
    if name == "brax_ppo":
        from brax.training.agents.ppo import networks as ppo_networks
        from brax.training.agents.ppo import train as brax_ppo

        n, unroll, minibatches, epochs, steps = scale["ppo"]
        factory = functools.partial(
            ppo_networks.make_ppo_networks,
            policy_hidden_layer_sizes=HIDDEN,
            value_hidden_layer_sizes=HIDDEN,
            activation=nn.relu,
        )
        make_policy, params, _ = brax_ppo.train(
            num_timesteps=steps,
            num_envs=n,
            batch_size=n // minibatches,
            num_minibatches=minibatches,
            unroll_length=unroll,
            num_updates_per_batch=epochs,
            entropy_cost=0.0,
            clipping_epsilon=0.2,
            gae_lambda=0.95,
            max_grad_norm=0.5,
            network_factory=factory,
            deterministic_eval=True,
            **common,
        )
    else:
        from brax.training.agents.sac import networks as sac_networks
        from brax.training.agents.sac import train as brax_sac

        n, batch, updates, steps = scale["off"]
        factory = functools.partial(sac_networks.make_sac_networks, hidden_layer_sizes=HIDDEN, activation=nn.relu)
        make_policy, params, _ = brax_sac.train(
            num_timesteps=steps,
            num_envs=n,
            batch_size=batch,
            grad_updates_per_step=updates,
            min_replay_size=10 * n if n >= 512 else 1_000,
            max_replay_size=max(1_000_000 if n >= 512 else 100_000, 10 * n),
            tau=0.005,
            network_factory=factory,
            deterministic_eval=True,
            **common,
        )
    total_s = time.perf_counter() - start
    policy = make_policy(params, deterministic=True)
    final = _final_eval(env, lambda obs, k: jax.vmap(policy)(obs, jax.random.split(k, obs.shape[0]))[0])
    sps = [p["sps"] for p in curve[2:] if np.isfinite(p["sps"])]
    first_epoch = curve[1]["wall_s"] - curve[0]["wall_s"] if len(curve) > 1 else None
    return {
        "trainer": name.replace("_", " "),
        "env_steps": curve[-1]["env_steps"] if curve else None,
        "env_steps_per_s": float(np.median(sps)) if sps else None,
        "first_epoch_s": first_epoch,  # brax's compilation happens inside its first training epoch
        "total_s": total_s,
        "time_to": {str(t): _first_time(curve, t) for t in THRESHOLDS},
        "final_eval_success": final,
        "curve": curve,
    }


def build(name: str, scale: dict, env):
    (pn, unroll, minibatches, epochs, psteps), (on, batch, updates, osteps) = scale["ppo"], scale["off"]
    chunks = scale["chunks"]
    if name == "ppo":
        cfg = ppo.PPOConfig(
            total_steps=psteps,
            num_envs=pn,
            unroll_length=unroll,
            num_minibatches=minibatches,
            update_epochs=epochs,
            num_chunks=chunks,
        )
        return ppo.make(cfg, env)
    off = dict(
        total_steps=osteps,
        num_envs=on,
        batch_size=batch,
        grad_updates_per_step=updates,
        learning_starts=10 * on if on >= 512 else 1_000,
        buffer_size=max(1_000_000 if on >= 512 else 100_000, 10 * on),
        num_chunks=chunks,
    )
    if name == "sac":
        return sac.make(sac.SACConfig(**off), env)
    return td3.make((td3.TD3Config if name == "td3" else td3.DDPGConfig)(**off), env)


def _ratios(results: dict) -> dict:
    """Ours over brax's: env steps/s, and wall time to a success rate of 0.9 and of 0.99 (null where
    either lacks it)."""

    def ratio(a, b, key):
        x, y = results.get(a, {}), results.get(b, {})
        if key == "sps":
            x, y = x.get("env_steps_per_s"), y.get("env_steps_per_s")
        else:
            x, y = x.get("time_to", {}).get(key), y.get("time_to", {}).get(key)
        return x / y if x and y else None

    out = {}
    for algo in ("ppo", "sac"):
        out[f"{algo}_vs_brax"] = ratio(algo, f"brax_{algo}", "sps")
        out[f"{algo}_solve_time_vs_brax"] = ratio(algo, f"brax_{algo}", "0.9")
        out[f"{algo}_time_to_0.99_vs_brax"] = ratio(algo, f"brax_{algo}", "0.99")
    return out


def main() -> None:
    parser = arguments(__doc__, "train_throughput")
    names = ["ppo", "brax_ppo", "sac", "brax_sac", "td3", "ddpg"]
    parser.add_argument("--only", nargs="+", choices=names, default=names)
    parser.add_argument("--scale", choices=sorted(SCALES), default="gpu")
    parser.add_argument(
        "--previous", type=Path, default=None, help="a JSON of an earlier call on the same machine to merge with"
    )
    args = parser.parse_args()
    scale = SCALES[args.scale]
    env_config = ReachConfig(**scale.get("env", {}))  # max_speed 0.2, reward joint, 50 steps
    env = PandaReach(env_config)
    record = header(args.name)
    shaping = f", shaping {env_config.shaping:g}" if env_config.shaping else ""
    record.update(
        scale=args.scale, settings=scale, env=f"panda (max_speed 0.2, reward joint{shaping})", thresholds=THRESHOLDS
    )
    results = {}
    if args.previous:
        previous = json.loads(args.previous.read_text())
        if previous["device"] != record["device"]:
            parser.error(f"--previous ran on {previous['device']}, this run on {record['device']}")
        results.update(previous["results"])
        record["previous_date"] = previous["date"]
    for name in args.only:
        results[name] = (
            run_brax(name, env, scale) if name.startswith("brax") else run_ours(name, build(name, scale, env), env)
        )
        r = results[name]
        print(
            f"{r['trainer']:>12}: {r['env_steps_per_s'] or float('nan'):>12,.0f} env steps/s  "
            f"to 0.9: {r['time_to']['0.9']}  to 0.99: {r['time_to']['0.99']}  final {r['final_eval_success']:.3f}",
            flush=True,
        )
        record["results"] = results
        record["ratios"] = _ratios(results)
        write(args.name, record, args.out, args.overwrite)  # after every trainer: a crash keeps what was measured

    print(f"ratios: {record['ratios']}")
    print(f"wrote {write(args.name, record, args.out, args.overwrite)}")


if __name__ == "__main__":
    main()
