"""Train an agent: `python -m mjxrl.train env=panda algo=sac [key=value ...]`.

The run directory (`hydra.run.dir=DIR`) receives the resolved `config.yaml`, `metrics.csv`,
TensorBoard scalars under `tensorboard/`, orbax checkpoints under `checkpoints/` and `eval.json`
(a deterministic evaluation with the fixed `eval_seed`, beside a uniform random policy's).
"""

import json
import sys
import time

import jax
import jax.numpy as jnp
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
    """The trained policy (deterministic) and a uniform random policy on the same episodes.

    With several seeds, `policy` holds the means over seeds, `policy_std` the standard deviations
    and `per_seed` each seed's own figures.
    """
    key = jax.random.PRNGKey(cfg.run.eval_seed)
    n, length = cfg.run.eval_episodes, env.episode_length

    def trained(s):
        return evaluate(env, lambda obs, _: learner.policy(s, obs), key, n, length)

    random = jax.jit(lambda k: evaluate(env, _random_policy(env), k, n, length))
    result = {"eval_seed": cfg.run.eval_seed, "random_policy": _summary(random(key))}
    if cfg.run.seeds == 1:
        result["policy"] = _summary(jax.jit(trained)(state))
        return result
    episodes = jax.device_get(jax.jit(jax.vmap(trained))(state))
    per_seed = [_summary(jax.tree.map(lambda x, i=i: x[i], episodes)) for i in range(cfg.run.seeds)]
    numeric = [k for k, v in per_seed[0].items() if isinstance(v, float)]
    result["policy"] = {"seeds": cfg.run.seeds, **{k: float(np.mean([p[k] for p in per_seed])) for k in numeric}}
    result["policy_std"] = {k: float(np.std([p[k] for p in per_seed])) for k in numeric}
    result["per_seed"] = per_seed
    return result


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
        rate = f"{row['steps_per_second']:,.0f}"
        ret, success = f"{row.get('return', np.nan):.2f}", f"{row.get('success_rate', np.nan):.2f}"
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


class _Program:
    """The compiled pieces of one run: for one seed, or vmapped over `seeds` independent seeds."""

    def __init__(self, learner, seeds: int):
        self.learner, self.seeds = learner, seeds
        self.init = jax.vmap(learner.init) if seeds > 1 else learner.init
        self._train: dict[int, object] = {}

    def keys(self, seed: int) -> jax.Array:
        """Seed i of a multi-seed run draws what a single run with `seed + i` draws."""
        if self.seeds == 1:
            return jax.random.PRNGKey(seed)
        return jnp.stack([jax.random.PRNGKey(seed + i) for i in range(self.seeds)])

    def compile(self, state, iterations: int) -> float:
        """Compile the chunk of `iterations` iterations (once); the seconds it took."""
        if iterations in self._train:
            return 0.0
        tick = time.perf_counter()
        fn = lambda s: self.learner.train(s, iterations)  # noqa: E731
        fn = jax.vmap(fn) if self.seeds > 1 else fn
        self._train[iterations] = jax.jit(fn).lower(state).compile()
        return time.perf_counter() - tick

    def train(self, state, iterations: int):
        return self._train[iterations](state)


def _env_steps(state) -> int:
    return int(np.asarray(jax.device_get(state.env_steps)).reshape(-1)[0])


def _row(metrics: dict, seeds: int) -> dict:
    """Chunk metrics as CSV columns: as they are for one seed; mean, std and per seed for several."""
    metrics = {k: np.asarray(v, np.float64) for k, v in jax.device_get(metrics).items()}
    if "success" in metrics:
        metrics["success_rate"] = metrics.pop("success")
    if seeds == 1:
        return {k: float(v) for k, v in metrics.items()}
    row = {k: float(np.mean(v)) for k, v in metrics.items()}
    for k in ("success_rate", "return"):
        if k in metrics:
            row[f"{k}_std"] = float(np.std(metrics[k]))
            row.update({f"{k}_seed{i}": float(x) for i, x in enumerate(metrics[k])})
    return row


_RESUMABLE = {"algo.total_steps", "algo.num_chunks", "resume", "run_dir", "checkpoint_every", "keep_checkpoints"}


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def _check_resumable(saved: dict, cfg: config.Config) -> None:
    now = _flat(cfg.to_dict())
    for key, value in _flat(saved).items():
        if key not in _RESUMABLE and now.get(key) != value:
            raise config.ConfigError(
                f"cannot resume {cfg.run_dir}: it was trained with {key}={value!r}, not {now.get(key)!r}; "
                f"only {', '.join(sorted(k for k in _RESUMABLE if '.' in k))} may change on resume"
            )


def _start(cfg: config.Config, program: _Program, checkpointer: Checkpointer, console: Console):
    """(state, setup seconds): restored from the newest readable checkpoint, or freshly initialised."""
    tick = time.perf_counter()
    keys = program.keys(cfg.run.seed)
    if checkpointer.steps():
        if not cfg.run.resume:
            raise config.ConfigError(
                f"{cfg.run_dir} already holds checkpoints (env steps {', '.join(map(str, checkpointer.steps()))}); "
                "pass resume=true to continue that run, or choose another hydra.run.dir"
            )
        template = jax.eval_shape(program.init, keys)
        restored = checkpointer.restore(template)
        if restored is None:
            raise config.ConfigError(f"no readable checkpoint in {checkpointer.directory}")
        state, meta, step = restored
        _check_resumable(meta["config"], cfg)
        console.print(f"resumed from the checkpoint at {step:,} env steps", highlight=False)
        return state, time.perf_counter() - tick
    if cfg.run.resume:
        console.print(f"resume=true but {checkpointer.directory} holds no checkpoint: starting afresh", highlight=False)
    state = jax.block_until_ready(jax.jit(program.init)(keys))
    return state, time.perf_counter() - tick


def run(cfg: config.Config, env, learner) -> dict:
    """Train as `cfg` says, writing everything into `cfg.run_dir`; returns the evaluation."""
    run_dir = cfg.run_dir
    console = Console(stderr=True)
    checkpointer = Checkpointer(run_dir / "checkpoints", keep=cfg.run.keep_checkpoints)
    program = _Program(learner, cfg.run.seeds)
    try:
        state, setup_time = _start(cfg, program, checkpointer, console)
    except config.ConfigError:
        checkpointer.close()
        raise
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    total = learner.total_steps
    seeds = f" x {cfg.run.seeds} seeds" if cfg.run.seeds > 1 else ""
    console.print(
        f"[bold]{cfg.algo_name}[/] on [bold]{cfg.env_name}[/]: {total:,} env steps{seeds} -> {run_dir}",
        highlight=False,
    )

    start_steps = _env_steps(state)
    logger = RunLogger(run_dir, resume_from=start_steps if cfg.run.resume else None)
    display = _Display(total)
    train_time, chunk = 0.0, 0
    try:
        while (done := learner.iterations_done(_env_steps(state))) < learner.iterations:
            iterations = min(learner.chunk_iterations, learner.iterations - done)
            setup_time += program.compile(state, iterations)
            tick = time.perf_counter()
            state, metrics = program.train(state, iterations)
            metrics = jax.device_get(metrics)
            elapsed = time.perf_counter() - tick
            train_time += elapsed
            chunk += 1
            steps = _env_steps(state)
            row = {
                "env_steps": steps,
                "wall_time": round(setup_time + train_time, 3),
                "steps_per_second": iterations * learner.steps_per_iteration * cfg.run.seeds / elapsed,
                **_row(metrics, cfg.run.seeds),
            }
            logger.log(row)
            display.update(row, total)
            if chunk % cfg.run.checkpoint_every == 0 or done + iterations == learner.iterations:
                meta = {"env_steps": steps, "wall_time": row["wall_time"], "config": cfg.to_dict()}
                checkpointer.save(steps, state, meta)
    finally:
        display.close()
        logger.close()
        checkpointer.close()

    result = final_evaluation(cfg, env, learner, state)
    result.update(env_steps=_env_steps(state), train_seconds=round(train_time, 2), setup_seconds=round(setup_time, 2))
    (run_dir / "eval.json").write_text(json.dumps(result, indent=2) + "\n")
    ours, rand = result["policy"].get("success_rate", np.nan), result["random_policy"].get("success_rate", np.nan)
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
        run(cfg, env, learner)
    except config.ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
