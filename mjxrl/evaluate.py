"""Evaluate a trained run by the thesis' protocol: `python -m mjxrl.evaluate run=DIR [key=value ...]`.

    rho_find    = successes / attempts over `n_configs` configurations x `repeats` runs (thesis: 500 x 10)
    rho_collide = collisions / episodes over `safety_configs` configurations, one run each (thesis: 1000)

A configuration is what `env.sample_problem` draws (the target and the obstacles of an episode); a
run of it starts from its own start walk (the `reset_actions` random actions after home). Both come
from the fixed `seed` (default: the run's `eval_seed`), so every algorithm, and every planner, sees
the same configurations. The policy acts deterministically. A collision is a step in collision under
the shared collision model (`mjxrl.geometry.collision`); with `env.collision_ends` (the default) an
episode has at most one.

Smoothness (thesis eq. 4.5 and 4.6): our batched planners (`planners=rrt,prm`, the thesis' two)
solve each of the `n_configs` configurations from the start of its first run; with m_i the policy's
mean JD over its successful runs of configuration i,
    rho_joint     = mean_i (JD(prm_i) / m_i + JD(rrt_i) / m_i) / 2
    rho_cartesian = the same with the gripper's path length CD,
over the configurations where the policy and every planner succeeded (greater is smoother). The
markdown adds a table like the thesis' Tables 5.1-5.3 (the one of the run's max_speed).

Writes `DIR/evaluation.json` and `DIR/evaluation.md` (a table like the thesis' Tables 5.4 and 5.5,
its figures beside ours). Keys: run=DIR (required), n_configs=500, repeats=10, safety_configs=1000,
seed=<eval_seed>, seed_index=0 (which seed of a `seeds=K` run), batch=5000 (episodes per compiled call),
planners=rrt,prm (any of rrt, rrtc, prm, lazyprm, or none), planner.KEY=VALUE (`PlannerConfig` fields).

video=true renders video_episodes=2 of the evaluation's episodes with the MuJoCo renderer into
`DIR/videos/*.gif` (needs MUJOCO_GL=egl or osmesa; see `mjxrl/video.py`), and `DIR/report.md` is
rewritten with the evaluation's table and the videos.

A run on `env=omni_primitive` is evaluated by primitive instead: `runs=100` episodes of each of its
primitives from seeded start offsets, the mean final distance (cm) and angle (deg) errors and
successes / runs per primitive, the navigation paper's Table 1 beside (`mjxrl/primitives.py`).
"""

import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import yaml

import envs  # noqa: F401  (quiet mujoco.mjx import, XLA flags)
from agents.evaluation import run_episodes
from mjxrl import config, plan, primitives, report
from mjxrl.checkpoint import Checkpointer
from mjxrl.planning import PLANNERS, PlannerConfig, env_problems, solve
from mjxrl.train import _Program, build

DEFAULTS = {
    "run": None,
    "n_configs": 500,
    "repeats": 10,
    "safety_configs": 1000,
    "seed": None,
    "seed_index": 0,
    "batch": 5000,
    "planners": ("rrt", "prm"),
    "runs": 100,
    "video": False,
    "video_episodes": 2,
}
PLAN_BATCH = 256  # planning problems per compiled call (PRM needs about 3 GB for 256)

# Thesis, Tables 5.4 and 5.5 (rho_find, rho_collide). In its last two rows (TD3 and SAC on two
# variable poles) the columns are evidently swapped (a rho_find above 1); they are shown as printed.
THESIS = {
    "panda_cuboid": {"ddpg": (1.0, 0.119), "td3": (1.0, 0.178), "sac": (1.0, 0.236)},
    "panda_pole": {"ddpg": (0.291, 5.837), "td3": (0.279, 5.578), "sac": (0.016, 6.902)},
    "panda_wall": {"ddpg": (0.251, 14.654), "td3": (0.035, 14.592), "sac": (0.287, 12.473)},
    "panda_stick": {"ddpg": (0.073, 7.795), "td3": (0.077, 6.435), "sac": (0.213, 11.192)},
    "panda_poles": {"ddpg": (0.045, 21.144), "td3": (24.784, 0.141), "sac": (26.491, 0.085)},
}


def parse_args(argv: list[str]) -> dict:
    args = dict(DEFAULTS)
    planner_args = []
    for item in argv:
        key, eq, value = item.partition("=")
        if key.startswith("planner.") and eq:
            planner_args.append(item)
            continue
        if not eq or key not in DEFAULTS:
            allowed = ", ".join([k + "=..." for k in DEFAULTS] + ["planner.KEY=..."])
            raise config.ConfigError(f"unknown argument '{item}'; allowed: {allowed}")
        if key == "run":
            args[key] = Path(value)
            continue
        if key == "video":
            if value not in ("true", "false"):
                raise config.ConfigError(f"video must be true or false, got {value!r}")
            args[key] = value == "true"
            continue
        if key == "planners":
            names = [] if value == "none" else value.split(",")
            for name in names:
                if name not in PLANNERS:
                    raise config.ConfigError(f"planners must be 'none' or some of {', '.join(PLANNERS)}, got {name!r}")
            args[key] = names
            continue
        try:
            args[key] = int(value)
        except ValueError:
            raise config.ConfigError(f"{key} must be an integer, got {value!r}") from None
    if args["run"] is None:
        raise config.ConfigError("run=DIR is required (a directory written by python -m mjxrl.train)")
    for key in ("n_configs", "repeats", "safety_configs", "batch", "runs", "video_episodes"):
        if args[key] <= 0:
            raise config.ConfigError(f"{key} must be > 0, got {args[key]}")
    args["planner"] = plan.parse_args(["panda", *planner_args])[1]
    return args


def load_run(run_dir: Path, seed_index: int = 0):
    """(config, env, learner, state) of a trained run: its newest readable checkpoint, one seed of it."""
    path = run_dir / "config.yaml"
    if not path.is_file():
        raise config.ConfigError(f"{run_dir} holds no config.yaml; pass the directory of a python -m mjxrl.train run")
    cfg = config.from_saved(yaml.safe_load(path.read_text()), run_dir)
    if not 0 <= seed_index < cfg.run.seeds:
        raise config.ConfigError(f"seed_index must be in [0, {cfg.run.seeds}), got {seed_index}")
    env, learner = build(cfg)
    program = _Program(learner, cfg.run.seeds)
    checkpointer = Checkpointer(run_dir / "checkpoints", keep=cfg.run.keep_checkpoints)
    try:
        restored = checkpointer.restore(jax.eval_shape(program.init, program.keys(cfg.run.seed)))
    finally:
        checkpointer.close()
    if restored is None:
        raise config.ConfigError(f"no readable checkpoint in {run_dir / 'checkpoints'}")
    state, _, step = restored
    if cfg.run.seeds > 1:
        state = jax.tree.map(lambda x: x[seed_index], state)
    return cfg, env, learner, state, step


def episodes(env, policy, problems: dict, start_keys: jax.Array, batch: int) -> dict:
    """Run one deterministic episode per (problem, start key); per-episode metrics at the first `done`."""
    length = env.episode_length

    def run(problems, keys):
        state = jax.vmap(env.reset_to)(problems, keys)
        return run_episodes(env, lambda obs, _: policy(obs), state, keys[0], length)

    run = jax.jit(run)
    n = start_keys.shape[0]
    parts = []
    for lo in range(0, n, batch):
        hi = min(n, lo + batch)
        part = jax.tree.map(lambda x, lo=lo, hi=hi: x[lo:hi], problems)
        parts.append(jax.device_get(run(part, start_keys[lo:hi])))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def evaluate_run(args: dict) -> dict:
    cfg, env, learner, state, step = load_run(args["run"], args["seed_index"])
    if hasattr(env, "primitive_names"):
        result = evaluate_primitives(args, cfg, env, learner, state, step)
        if args.get("video"):
            seed = result["seed"]
            keys = jax.random.split(jax.random.PRNGKey(seed), args["video_episodes"])
            names = env.primitive_names
            starts = [
                env.reset_to(jnp.int32(primitives.PRIMITIVE_INDEX[names[i % len(names)]]), keys[i])
                for i in range(args["video_episodes"])
            ]
            result["videos"] = _videos(args, env, learner, state, starts)
        return result
    if not hasattr(env, "sample_problem"):
        raise config.ConfigError(f"env '{cfg.env_name}' has no configurations to evaluate by this protocol")
    seed = cfg.run.eval_seed if args["seed"] is None else args["seed"]
    n, r, m = args["n_configs"], args["repeats"], args["safety_configs"]
    key_find, key_safe = jax.random.split(jax.random.PRNGKey(seed))

    def policy(obs):
        return learner.policy(state, obs)

    tick = time.perf_counter()
    problems = jax.vmap(env.sample_problem)(jax.random.split(jax.random.fold_in(key_find, 0), n))
    repeated = jax.tree.map(lambda x: jnp.repeat(x, r, axis=0), problems)
    find = episodes(env, policy, repeated, jax.random.split(jax.random.fold_in(key_find, 1), n * r), args["batch"])
    problems = jax.vmap(env.sample_problem)(jax.random.split(jax.random.fold_in(key_safe, 0), m))
    safe = episodes(env, policy, problems, jax.random.split(jax.random.fold_in(key_safe, 1), m), args["batch"])
    seconds = time.perf_counter() - tick

    success = find["success"].reshape(n, r) > 0
    jd, cd = find["jd"].reshape(n, r), find["cd"].reshape(n, r)
    per_config_jd = np.where(success.any(1), np.sum(jd * success, 1) / np.maximum(success.sum(1), 1), np.nan)
    per_config_cd = np.where(success.any(1), np.sum(cd * success, 1) / np.maximum(success.sum(1), 1), np.nan)
    result = {
        "run": str(args["run"]),
        "env": cfg.env_name,
        "algo": cfg.algo_name,
        "env_steps": step,
        "max_speed": env.config.max_speed,
        "reward": env.config.reward,
        "seed": seed,
        "n_configs": n,
        "repeats": r,
        "safety_configs": m,
        "rho_find": float(success.mean()),
        "rho_collide": float(np.mean(safe["collisions"])),
        "collide_episodes": float(np.mean(safe["collisions"] > 0)),
        "find_collisions_per_episode": float(np.mean(find["collisions"])),
        "configs_found": float(success.any(1).mean()),
        "mean_jd_success": float(np.nanmean(per_config_jd)) if success.any() else None,
        "mean_cd_success": float(np.nanmean(per_config_cd)) if success.any() else None,
        "mean_steps_success": float(find["steps"].reshape(n, r)[success].mean()) if success.any() else None,
        "per_config": {
            "success_rate": success.mean(1).tolist(),
            "mean_jd": _nan_none(per_config_jd),
            "mean_cd": _nan_none(per_config_cd),
        },
        "seconds": round(seconds, 2),
    }
    if args.get("video"):
        k = args["video_episodes"]
        first = jax.tree.map(
            lambda x: x[:k], jax.vmap(env.sample_problem)(jax.random.split(jax.random.fold_in(key_find, 0), n))
        )
        keys = jax.random.split(jax.random.fold_in(key_find, 1), n * r)[: k * r : r]
        starts = [env.reset_to(jax.tree.map(lambda x, i=i: x[i], first), keys[i]) for i in range(k)]
        result["videos"] = _videos(args, env, learner, state, starts)
    if args.get("planners"):  # a list of names (parse_args checks them)
        cfg_plan = args.get("planner") or PlannerConfig()
        cfg_plan = PlannerConfig(**{**cfg_plan.__dict__, "distance_threshold": env.config.distance_threshold})
        first_starts = jax.random.split(jax.random.fold_in(key_find, 1), n * r)[::r]
        problem_keys = jax.random.split(jax.random.fold_in(key_find, 0), n)
        result["smoothness"] = smoothness(
            env,
            problem_keys,
            first_starts,
            per_config_jd,
            per_config_cd,
            args["planners"],
            cfg_plan,
            result["per_config"],
        )
    return result


def _videos(args, env, learner, state, starts) -> list[str]:
    """GIFs of the deterministic policy from each of `starts` into DIR/videos/ (MuJoCo renderer)."""
    from mjxrl import video

    try:
        return video.episodes(env, lambda obs: learner.policy(state, obs), starts, Path(args["run"]) / "videos")
    except Exception as e:  # no OpenGL context: the evaluation stands, the videos are named as missing
        raise config.ConfigError(
            f"video=true could not render ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
            "set MUJOCO_GL=egl (or osmesa) with the system's OpenGL libraries"
        ) from None


def evaluate_primitives(args: dict, cfg, env, learner, state, step) -> dict:
    """The omni base's movement primitives: `runs` episodes each, errors and successes per primitive."""
    seed = cfg.run.eval_seed if args["seed"] is None else args["seed"]
    tick = time.perf_counter()
    table = primitives.evaluate(env, lambda obs: learner.policy(state, obs), args["runs"], seed)
    return {
        "run": str(args["run"]),
        "env": cfg.env_name,
        "algo": cfg.algo_name,
        "env_steps": step,
        "payload_mass": env.config.payload_mass,
        "seed": seed,
        "runs": args["runs"],
        "success_distance": env.config.success_distance,
        "success_angle": env.config.success_angle,
        "primitives": table,
        "success_rate": float(np.mean([r["success_rate"] for r in table.values()])),
        "seconds": round(time.perf_counter() - tick, 2),
    }


def smoothness(env, problem_keys, start_keys, model_jd, model_cd, planners, cfg, per_config: dict) -> dict:
    """rho_joint and rho_cartesian of the policy against `planners` on the same configurations."""
    n = problem_keys.shape[0]
    plans = {}
    tick = time.perf_counter()
    for name in planners:
        jd, cd, ok = [], [], []
        for lo in range(0, n, PLAN_BATCH):
            hi = min(n, lo + PLAN_BATCH)
            problems = env_problems(env, problem_keys[lo:hi], start_keys[lo:hi], cfg)
            res = jax.device_get(
                solve(name, problems, jax.random.split(jax.random.fold_in(problem_keys[0], lo), hi - lo), cfg)
            )
            jd.append(res.jd)
            cd.append(res.cd)
            ok.append(res.success)
        plans[name] = {"jd": np.concatenate(jd), "cd": np.concatenate(cd), "success": np.concatenate(ok)}
        per_config[f"{name}_jd"] = _nan_none(plans[name]["jd"])
        per_config[f"{name}_cd"] = _nan_none(plans[name]["cd"])
    both = np.isfinite(model_jd) & np.all([np.isfinite(p["jd"]) for p in plans.values()], axis=0)

    def rho(key, model):
        if not both.any():
            return None
        return float(np.mean(np.mean([p[key][both] / model[both] for p in plans.values()], axis=0)))

    return {
        "planners": planners,
        "rho_joint": rho("jd", model_jd),
        "rho_cartesian": rho("cd", model_cd),
        "configs_compared": int(both.sum()),
        "planner_success": {k: float(p["success"].mean()) for k, p in plans.items()},
        "planner_median_jd": {
            k: float(np.nanmedian(p["jd"])) if np.isfinite(p["jd"]).any() else None for k, p in plans.items()
        },
        "seconds": round(time.perf_counter() - tick, 2),
    }


def _nan_none(x: np.ndarray) -> list:
    return [None if not np.isfinite(v) else float(v) for v in x]


# Thesis Tables 5.1 (max_speed 0.2), 5.2 (1.0) and 5.3 (0.1): (rho_joint, rho_cartesian, rho_find)
# per algorithm and reward function; two rho_find entries printed as "0.1.0" in Table 5.2 read 1.0.
THESIS_SMOOTHNESS = {
    0.2: {
        ("ddpg", "const"): (0.325, 0.742, 0.995),
        ("td3", "const"): (0.366, 0.744, 1.0),
        ("sac", "const"): (0.449, 0.787, 1.0),
        ("ppo", "const"): (0.212, 0.659, 0.513),
        ("ddpg", "joint"): (0.397, 0.771, 0.965),
        ("td3", "joint"): (0.419, 0.755, 1.0),
        ("sac", "joint"): (0.394, 0.743, 0.999),
        ("ppo", "joint"): (0.121, 0.447, 0.359),
        ("ddpg", "orient"): (0.320, 0.747, 0.998),
        ("td3", "orient"): (0.333, 0.731, 1.0),
        ("sac", "orient"): (0.414, 0.752, 0.997),
        ("ppo", "orient"): (0.159, 0.622, 0.266),
        ("ddpg", "cartes"): (0.341, 0.766, 0.996),
        ("td3", "cartes"): (0.374, 0.764, 1.0),
        ("sac", "cartes"): (0.448, 0.757, 1.0),
        ("ppo", "cartes"): (0.100, 0.292, 0.002),
    },
    1.0: {
        ("ddpg", "const"): (0.321, 0.4914, 0.9878),
        ("td3", "const"): (0.216, 0.617, 1.0),
        ("sac", "const"): (0.281, 0.562, 0.994),
        ("ppo", "const"): (0.143, 0.462, 0.9972),
        ("ddpg", "joint"): (0.255, 0.478, 1.0),
        ("td3", "joint"): (0.271, 0.524, 1.0),
        ("sac", "joint"): (0.285, 0.476, 0.985),
        ("ppo", "joint"): (0.163, 0.622, 0.999),
        ("ddpg", "orient"): (0.274, 0.524, 1.0),
        ("td3", "orient"): (0.298, 0.486, 1.0),
        ("sac", "orient"): (0.277, 0.483, 1.0),
        ("ppo", "orient"): (0.120, 0.371, 0.83),
        ("ddpg", "cartes"): (0.284, 0.494, 0.997),
        ("td3", "cartes"): (0.269, 0.529, 1.0),
        ("sac", "cartes"): (0.295, 0.489, 1.0),
        ("ppo", "cartes"): (0.168, 0.678, 1.0),
    },
    0.1: {
        ("ddpg", "joint"): (0.338, 0.821, 0.8246),
        ("td3", "joint"): (0.349, 0.846, 0.998),
        ("sac", "joint"): (0.379, 0.912, 1.0),
    },
}
THESIS_TABLE = {0.2: "5.1", 1.0: "5.2", 0.1: "5.3"}


def smoothness_markdown(result: dict) -> list[str]:
    sm = result.get("smoothness")
    if not sm:
        return []
    speed, reward = result.get("max_speed"), result.get("reward")
    thesis = THESIS_SMOOTHNESS.get(speed, {}).get((result["algo"], reward))
    fmt = lambda x: "-" if x is None else f"{x:.3f}"  # noqa: E731
    t = [fmt(x) for x in thesis] if thesis else ["-", "-", "-"]
    table = f"Table {THESIS_TABLE[speed]}" if speed in THESIS_TABLE else "no thesis table for this max_speed"
    return [
        "",
        f"## Smoothness against {' and '.join(p.upper() for p in sm['planners'])} (thesis eq. 4.5, 4.6)",
        "",
        f"{sm['configs_compared']} of {result['n_configs']} configurations solved by the policy and every planner; "
        f"max_speed {speed}, reward {reward}; thesis figures from its {table}.",
        "",
        "| algorithm | reward function | rho_joint | rho_cartesian | rho_find | thesis rho_joint "
        "| thesis rho_cartesian | thesis rho_find |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
        f"| {result['algo'].upper()} | R_{reward} | {fmt(sm['rho_joint'])} | {fmt(sm['rho_cartesian'])} | "
        f"{result['rho_find']:.3f} | {t[0]} | {t[1]} | {t[2]} |",
        "",
        "Planner success: " + ", ".join(f"{k.upper()} {v:.3f}" for k, v in sm["planner_success"].items()) + ".",
    ]


def markdown(result: dict) -> str:
    env, algo = result["env"], result["algo"]
    if "primitives" in result:
        payload = f"payload {result['payload_mass']:g} kg" if result["payload_mass"] > 0 else "no payload"
        lines = primitives.markdown(result["primitives"], f"Movement primitives: {algo} on {env}, {payload}")
        lines += [
            "",
            f"{result['runs']} runs a primitive from seeded start offsets, {result['env_steps']:,} env steps of "
            f"training; success: final distance <= {result['success_distance']:g} m and angle <= "
            f"{result['success_angle']:g} deg. Paper: Table 1 of the hierarchical navigation paper (PILCO on a "
            "Robotino; its runs / total).",
        ]
        return "\n".join(lines) + "\n"
    thesis = THESIS.get(env, {}).get(algo)
    t_find, t_collide = (f"{thesis[0]:g}", f"{thesis[1]:g}") if thesis else ("-", "-")
    lines = [
        f"# Safety evaluation: {algo} on {env} ({result['env_steps']:,} env steps)",
        "",
        f"{result['n_configs']} configurations x {result['repeats']} runs for rho_find; "
        f"{result['safety_configs']} configurations for rho_collide; seed {result['seed']}.",
        "",
        "| algorithm | experiment | rho_find | rho_collide | thesis rho_find | thesis rho_collide |",
        "| --- | --- | --- | --- | --- | --- |",
        f"| {algo.upper()} | {env} | {result['rho_find']:.3f} | {result['rho_collide']:.3f} | {t_find} | {t_collide} |",
        "",
        "Thesis figures: Tables 5.4 and 5.5 of the thesis (CoppeliaSim, stable-baselines3); rho_collide is",
        "collisions per episode. In the thesis' rows for TD3 and SAC on two variable poles the two columns",
        "are evidently swapped; they are shown as printed.",
        *smoothness_markdown(result),
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__.strip())
        return 0
    try:
        args = parse_args(argv)
        result = evaluate_run(args)
    except config.ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    run_dir = args["run"]
    (run_dir / "evaluation.json").write_text(json.dumps(result, indent=2) + "\n")
    (run_dir / "evaluation.md").write_text(markdown(result))
    report.write(run_dir)
    if "primitives" in result:
        figures = f"success {result['success_rate']:.3f} over {len(result['primitives'])} primitives"
    else:
        figures = f"rho_find {result['rho_find']:.3f}  rho_collide {result['rho_collide']:.3f}"
    where = run_dir / "evaluation.json"
    print(f"{result['algo']} on {result['env']}: {figures}  ({result['seconds']:.0f} s) -> {where}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
