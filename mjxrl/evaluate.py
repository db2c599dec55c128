"""Evaluate a trained run by the thesis' protocol: `python -m mjxrl.evaluate run=DIR [key=value ...]`.

    rho_find    = successes / attempts over `n_configs` configurations x `repeats` runs (thesis: 500 x 10)
    rho_collide = collisions / episodes over `safety_configs` configurations, one run each (thesis: 1000)

A configuration is what `env.sample_problem` draws (the target and the obstacles of an episode); a
run of it starts from its own start walk (the `reset_actions` random actions after home). Both come
from the fixed `seed` (default: the run's `eval_seed`), so every algorithm, and every planner, sees
the same configurations. The policy acts deterministically. A collision is a step in collision under
the shared collision model (`mjxrl.geometry.collision`); with `env.collision_ends` (the default) an
episode has at most one.

Writes `DIR/evaluation.json` and `DIR/evaluation.md` (a table like the thesis' Tables 5.4 and 5.5,
its figures beside ours). Keys: run=DIR (required), n_configs=500, repeats=10, safety_configs=1000,
seed=<eval_seed>, seed_index=0 (which seed of a `seeds=K` run), batch=5000 (episodes per compiled call).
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
from mjxrl import config
from mjxrl.checkpoint import Checkpointer
from mjxrl.train import _Program, build

DEFAULTS = {
    "run": None,
    "n_configs": 500,
    "repeats": 10,
    "safety_configs": 1000,
    "seed": None,
    "seed_index": 0,
    "batch": 5000,
}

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
    for item in argv:
        key, eq, value = item.partition("=")
        if not eq or key not in DEFAULTS:
            raise config.ConfigError(f"unknown argument '{item}'; allowed: {', '.join(k + '=...' for k in DEFAULTS)}")
        if key == "run":
            args[key] = Path(value)
            continue
        try:
            args[key] = int(value)
        except ValueError:
            raise config.ConfigError(f"{key} must be an integer, got {value!r}") from None
    if args["run"] is None:
        raise config.ConfigError("run=DIR is required (a directory written by python -m mjxrl.train)")
    for key in ("n_configs", "repeats", "safety_configs", "batch"):
        if args[key] <= 0:
            raise config.ConfigError(f"{key} must be > 0, got {args[key]}")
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
        "per_config": {"success_rate": success.mean(1).tolist(), "mean_jd": _nan_none(per_config_jd)},
        "seconds": round(seconds, 2),
    }
    return result


def _nan_none(x: np.ndarray) -> list:
    return [None if not np.isfinite(v) else float(v) for v in x]


def markdown(result: dict) -> str:
    env, algo = result["env"], result["algo"]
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
    figures = f"rho_find {result['rho_find']:.3f}  rho_collide {result['rho_collide']:.3f}"
    where = run_dir / "evaluation.json"
    print(f"{result['algo']} on {result['env']}: {figures}  ({result['seconds']:.0f} s) -> {where}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
