"""Train an agent: `python -m mjxrl.train env=panda algo=sac [key=value ...]`.

The run directory (`hydra.run.dir=DIR`) receives the resolved `config.yaml`, `metrics.csv`,
TensorBoard scalars under `tensorboard/`, orbax checkpoints under `checkpoints/` and `eval.json`
(a deterministic evaluation with the fixed `eval_seed`, beside a uniform random policy's).
"""

import json
import sys
import time

import jax
import numpy as np
import yaml
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

import envs  # noqa: F401  (quiet mujoco.mjx import, XLA flags)
from agents.evaluation import evaluate
from mjxrl import config
from mjxrl.checkpoint import Checkpointer
from mjxrl.logger import RunLogger
from mjxrl.registry import ALGOS, ENVS

USAGE = __doc__.strip() + "\n\nGroups: " + ", ".join(f"{g}={'|'.join(r.names())}" for g, r in config.GROUPS.items())


def build(cfg: config.Config):
    """The environment and the learner a config describes."""
    env = ENVS.get(cfg.env_name).factory(cfg.env)
    try:
        learner = ALGOS.get(cfg.algo_name).factory(cfg.algo, env, network=cfg.run.network)
    except ValueError as e:
        raise config.ConfigError(str(e)) from None
    return env, learner


def _random_policy(env):
    def policy(obs, key):
        return jax.random.uniform(key, (obs.shape[0], env.action_size), minval=-1.0, maxval=1.0)

    return policy


def _summary(episodes: dict) -> dict:
    episodes = jax.device_get(episodes)
    out = {"episodes": int(episodes["return"].shape[0]), "mean_return": float(np.mean(episodes["return"]))}
    if "success" in episodes:
        success = episodes["success"] > 0
        out["success_rate"] = float(np.mean(success))
        for k in ("jd", "cd", "oc", "steps"):
            if k in episodes:
                out[f"mean_{k}"] = float(np.mean(episodes[k]))
                out[f"mean_{k}_success"] = float(np.mean(episodes[k][success])) if success.any() else None
    return out


def final_evaluation(cfg: config.Config, env, learner, state) -> dict:
    """The trained policy (deterministic) and a uniform random policy on the same episodes."""
    key = jax.random.PRNGKey(cfg.run.eval_seed)
    n, length = cfg.run.eval_episodes, env.episode_length
    trained = jax.jit(lambda s, k: evaluate(env, lambda obs, _: learner.policy(s, obs), k, n, length))
    random = jax.jit(lambda k: evaluate(env, _random_policy(env), k, n, length))
    return {
        "policy": _summary(trained(state, key)),
        "random_policy": _summary(random(key)),
        "eval_seed": cfg.run.eval_seed,
    }


class _Display:
    """A progress bar on a terminal; one plain line per chunk elsewhere (CI logs, files)."""

    def __init__(self, total_steps: int):
        self.console = Console(stderr=True)
        self.progress = None
        if self.console.is_terminal:
            self.progress = Progress(
                TextColumn("[bold]train"),
                BarColumn(),
                TextColumn("{task.completed:,.0f}/{task.total:,.0f} steps"),
                TextColumn("{task.fields[rate]} steps/s"),
                TextColumn("return {task.fields[ret]}"),
                TextColumn("success {task.fields[success]}"),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=self.console,
            )
            self.task = self.progress.add_task("train", total=total_steps, rate="-", ret="-", success="-")
            self.progress.start()

    def update(self, row: dict, total: int) -> None:
        rate, ret, success = f"{row['steps_per_second']:,.0f}", f"{row['return']:.2f}", f"{row['success_rate']:.2f}"
        if self.progress is not None:
            self.progress.update(self.task, completed=row["env_steps"], rate=rate, ret=ret, success=success)
        else:
            self.console.print(
                f"steps {row['env_steps']:,}/{total:,}  {rate} steps/s  return {ret}  success {success}",
                highlight=False,
            )

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()


def run(cfg: config.Config, env, learner) -> dict:
    """Train as `cfg` says, writing everything into `cfg.run_dir`; returns the evaluation."""
    run_dir = cfg.run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    total = learner.warmup_steps + learner.num_chunks * learner.chunk_steps
    console = Console(stderr=True)
    console.print(
        f"[bold]{cfg.algo_name}[/] on [bold]{cfg.env_name}[/]: {total:,} env steps -> {run_dir}", highlight=False
    )

    start = time.perf_counter()
    state = jax.block_until_ready(jax.jit(learner.init)(jax.random.PRNGKey(cfg.run.seed)))
    train = jax.jit(learner.train).lower(state).compile()
    setup_time = time.perf_counter() - start
    console.print(
        f"compiled and warmed up ({learner.warmup_steps:,} random steps) in {setup_time:.1f} s", highlight=False
    )

    checkpointer = Checkpointer(run_dir / "checkpoints", keep=cfg.run.keep_checkpoints)
    logger = RunLogger(run_dir)
    display = _Display(total)
    train_time = 0.0
    try:
        for chunk in range(learner.num_chunks):
            tick = time.perf_counter()
            state, metrics = train(state)
            metrics = jax.device_get(metrics)
            elapsed = time.perf_counter() - tick
            train_time += elapsed
            row = {
                "env_steps": int(state.env_steps),
                "wall_time": round(setup_time + train_time, 3),
                "steps_per_second": learner.chunk_steps / elapsed,
                "success_rate": float(metrics.pop("success", np.nan)),
                **{k: float(v) for k, v in metrics.items()},
            }
            logger.log(row)
            display.update(row, total)
            if (chunk + 1) % cfg.run.checkpoint_every == 0 or chunk + 1 == learner.num_chunks:
                meta = {"chunk": chunk + 1, "env_steps": row["env_steps"], "wall_time": row["wall_time"]}
                checkpointer.save(chunk + 1, state, {**meta, "config": cfg.to_dict()})
    finally:
        display.close()
        logger.close()
        checkpointer.close()

    result = final_evaluation(cfg, env, learner, state)
    result.update(
        env_steps=int(state.env_steps), train_seconds=round(train_time, 2), setup_seconds=round(setup_time, 2)
    )
    (run_dir / "eval.json").write_text(json.dumps(result, indent=2) + "\n")
    ours, rand = (
        result["policy"].get("success_rate", float("nan")),
        result["random_policy"].get("success_rate", float("nan")),
    )
    console.print(
        f"eval ({cfg.run.eval_episodes} episodes, seed {cfg.run.eval_seed}): success {ours:.3f} "
        f"(random policy {rand:.3f}) -> {run_dir / 'eval.json'}",
        highlight=False,
    )
    return result


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help") for a in argv):
        print(USAGE)
        return 0
    try:
        cfg = config.load(argv)
        env, learner = build(cfg)
    except config.ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    run(cfg, env, learner)
    return 0


if __name__ == "__main__":
    sys.exit(main())
