"""Sweeps as compiled programs: the cells of a sweep that share array shapes train as one program.

A cell is one configuration and one run directory. `plan` groups the cells whose configurations
differ only in their `seed` and in the env's traceable fields (`envs.base.Task.traceable`: for the
Panda reach task max_speed, reward, boost, step_penalty, collision_reward, collision_ends,
distance_threshold, target_range); every other difference (another env or scene, algorithm, network,
budget, number of envs) starts another group. A group is one `jax.vmap` over its cells: each cell's
PRNG key and its values of the fields that differ within the group are the mapped inputs, so a group
compiles once (its reset, one training chunk with the warm-up inside, one final evaluation) however many cells it
holds. Every cell writes the run directory `python -m mjxrl.train` writes (`mjxrl.runs`), so every
other command reads it as if it had run alone, and ends as that run alone ends (tests/test_sweeps.py).

`train_group(cfgs, deadline)` stops at the first chunk boundary after S seconds (after one chunk at
least), with every cell of the group saved; called again with the same cells
(`resume=true`), it continues each from its checkpoints. A cell whose losses turn non-finite is
marked `diverged` and trains on beside the others (its lane of the program cannot touch theirs).
"""

import json
import time
import warnings
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
import yaml
from rich.console import Console

from envs import episodes
from mjxrl import config, curves, driver, report, runs
from mjxrl.checkpoint import Checkpointer
from mjxrl.cli import UsageError
from mjxrl.logger import RunLogger
from mjxrl.registry import ALGOS, ENVS

# Top-level keys that never split a group (the seed is a mapped input; the others name the run).
_PER_CELL = ("seed", "resume", "run_dir")


def traceable(cfg: config.Config) -> tuple[str, ...]:
    return tuple(getattr(ENVS.get(cfg.env_name).factory, "traceable", ()))


def signature(cfg: config.Config) -> str:
    """What cells of one group share: the configuration less the seed, the run's name and the env's
    traceable fields."""
    d = cfg.to_dict()
    for k in _PER_CELL:
        d.pop(k, None)
    for f in traceable(cfg):
        d["env"].pop(f, None)
    return json.dumps(d, sort_keys=True, default=str)


def plan(cfgs: list[config.Config]) -> list[list[int]]:
    """The groups of `cfgs` (indices, in the order of their first cell). A multi-seed (`seeds=K`) or
    multi-device cell is a group of its own, trained by `mjxrl.train.run`."""
    groups: dict[str, list[int]] = {}
    for i, cfg in enumerate(cfgs):
        alone = cfg.run.seeds > 1 or cfg.run.devices != "1"
        groups.setdefault(f"alone {i}" if alone else signature(cfg), []).append(i)
    return list(groups.values())


def _hashable(v):
    return json.dumps(v, sort_keys=True, default=str)


class Group:
    """Cells that train as one program: cell i reads `values[f][i]` for every traceable field f in
    which the cells differ (the fields they share stay constants of the program)."""

    def __init__(self, cfgs: list[config.Config]):
        self.cfgs = cfgs
        self.env, self.learner = runs.build(cfgs[0])
        self.varying = [f for f in self.env.traceable if len({_hashable(getattr(c.env, f)) for c in cfgs}) > 1]
        self.values = {
            f: jnp.asarray(np.asarray([self.env.encode(f, getattr(c.env, f)) for c in cfgs])) for f in self.varying
        }
        for c in cfgs[1:] if self.varying else ():  # each cell's own values may make its scene unsatisfiable
            try:
                ENVS.get(c.env_name).factory(c.env).check_satisfiable()
            except ValueError as e:
                raise UsageError(f"{c.run_dir}: env={c.env_name}: {e}") from None
        self.keys = jnp.stack([jax.random.PRNGKey(c.run.seed) for c in cfgs])
        self._algo = ALGOS.get(cfgs[0].algo_name)
        self._train: dict[int, Callable] = {}

    def __len__(self) -> int:
        return len(self.cfgs)

    def learner_of(self, values: dict):
        """The learner of one cell whose env reads `values` (the group's learner when none vary)."""
        if not values:
            return self.learner
        cfg = self.cfgs[0]
        return self._algo.factory(cfg.algo, self.env.with_values(values), network=cfg.run.network)

    def env_of(self, values: dict):
        return self.env.with_values(values) if values else self.env

    def init(self):
        return jax.jit(jax.vmap(lambda k, v: self.learner_of(v).init(k)))(self.keys, self.values)

    def template(self):
        """The shapes of one cell's state (what each cell's checkpoints hold)."""
        return jax.eval_shape(self.learner.init, self.keys[0])

    def compiled(self, iterations: int) -> bool:
        return iterations in self._train

    def compile(self, state, iterations: int) -> float:
        if self.compiled(iterations):
            return 0.0
        tick = time.perf_counter()
        fn = jax.vmap(lambda s, v: self.learner_of(v).train(s, iterations))
        self._train[iterations] = jax.jit(fn).lower(state, self.values).compile()
        return time.perf_counter() - tick

    def train(self, state, iterations: int):
        return self._train[iterations](state, self.values)

    def final_evaluation(self, state) -> list[dict]:
        """Each cell's `train_eval.json` content: what `mjxrl.train.final_evaluation` gives a run alone."""
        cfg = self.cfgs[0]
        key, n = jax.random.PRNGKey(cfg.run.eval_seed), cfg.run.eval_episodes

        def trained(s, v):
            learner = self.learner_of(v)
            return episodes.evaluate(self.env_of(v), lambda obs, _: learner.policy(s, obs), key, n)

        def random(v):
            env = self.env_of(v)
            return episodes.evaluate(env, driver.random_policy(env), key, n)

        ours = jax.device_get(jax.jit(jax.vmap(trained))(state, self.values))
        rand = jax.device_get(jax.jit(jax.vmap(random))(self.values)) if self.values else None
        if rand is None:
            one = driver.summary(jax.device_get(jax.jit(lambda: random({}))()))
        out = []
        for i in range(len(self)):
            r = driver.summary(jax.tree.map(lambda x, i=i: x[i], rand)) if rand is not None else one
            out.append(
                {
                    "eval_seed": cfg.run.eval_seed,
                    "random_policy": r,
                    "policy": driver.summary(jax.tree.map(lambda x, i=i: x[i], ours)),
                }
            )
        return out


def _cell(tree, i: int):
    return jax.tree.map(lambda x: x[i], tree)


def _diverged(metrics: dict) -> bool:
    losses = [np.asarray(v) for k, v in metrics.items() if k != "episode" and "loss" in k]
    return any(not np.all(np.isfinite(v)) for v in losses)


def _start(group: Group, checkpointers: list[Checkpointer], console: Console):
    """The group's state: every cell restored at the newest step all of them hold, or all fresh."""
    cfgs = group.cfgs
    held = [set(c.steps()) for c in checkpointers]
    if all(cfg.run.resume for cfg in cfgs) and all(held):
        common = set.intersection(*held)
        if common:
            template, parts = group.template(), []
            for cfg, ck in zip(cfgs, checkpointers, strict=True):
                restored = ck.restore(template, at_most=max(common))
                if restored is None:
                    raise UsageError(f"no checkpoint in {ck.directory} could be read back (see the warnings above)")
                state, meta, step = restored
                runs.check_resumable(meta["config"], cfg)
                parts.append((state, step))
            steps = {s for _, s in parts}
            if len(steps) == 1:
                console.print(f"resumed {len(cfgs)} cell(s) from their checkpoints at {steps.pop():,} env steps")
                return runs.commit(jax.tree.map(lambda *xs: jnp.stack(xs), *[s for s, _ in parts])), True
    console.print(f"initialising {len(cfgs)} cell(s) (compiling the reset) ...", highlight=False)
    return runs.commit(jax.block_until_ready(group.init())), False


def train_group(cfgs: list[config.Config], deadline: float = float("inf"), console: Console | None = None) -> list:
    """Train the cells of one group (see `plan`) into their run directories.

    Returns per cell {"run_dir", "status" (finished | stopped | diverged), "env_steps", "result"
    (the train_eval.json content, None when stopped), "compile_seconds", "train_seconds"}."""
    console = console or Console(stderr=True)
    where = [runs.RunDir(c.run_dir) for c in cfgs]
    for cfg, w in zip(cfgs, where, strict=True):
        runs.check_start(cfg, runs.checkpoint_steps(w.checkpoints))
    tick = time.perf_counter()
    group = Group(cfgs)
    checkpointers = [Checkpointer(w.checkpoints, keep=c.run.keep_checkpoints) for c, w in zip(cfgs, where, strict=True)]
    loggers = []
    try:
        state, resumed = _start(group, checkpointers, console)
        setup = time.perf_counter() - tick
        for cfg, w in zip(cfgs, where, strict=True):
            w.path.mkdir(parents=True, exist_ok=True)
            w.config.write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
        learner = group.learner
        start = int(np.asarray(jax.device_get(state.env_steps)).reshape(-1)[0])
        loggers = [RunLogger(w.metrics, w.tensorboard, resume_from=start if resumed else None) for w in where]
        total = learner.total_steps
        what = f"{cfgs[0].algo_name} on {cfgs[0].env_name}"
        varying = f" (cells differ in {', '.join(['seed', *group.varying])})"
        console.print(f"[bold]{what}[/]: {len(cfgs)} cell(s) x {total:,} env steps{varying}", highlight=False)
        display = driver.Display(total, start)
        diverged = [False] * len(cfgs)
        train_time = compile_time = 0.0
        trained, chunk, stopped = 0, 0, False
        try:
            while (done := learner.iterations_done(driver.env_steps(state))) < learner.iterations:
                iterations = min(learner.chunk_iterations, learner.iterations - done)
                state, metrics, compile_s, elapsed = driver.chunk(group, state, iterations, display)
                compile_time += compile_s
                train_time += elapsed
                chunk += 1
                trained += iterations * learner.steps_per_iteration
                steps = driver.env_steps(state)
                rows = []
                for i in range(len(cfgs)):
                    m = _cell(metrics, i)
                    diverged[i] |= _diverged(m)
                    row = {
                        "env_steps": steps,
                        "wall_time": round(setup + compile_time + train_time, 3),
                        "steps_per_second": iterations * learner.steps_per_iteration / elapsed,
                        **driver.row(m, 1),
                    }
                    loggers[i].log(row)
                    rows.append(row)
                with np.errstate(all="ignore"), warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)  # no cell ended an episode: NaN
                    keys = [k for k in ("return", "success_rate") if k in rows[0]]
                    mean = {k: float(np.nanmean([r[k] for r in rows])) for k in keys}
                rate = len(cfgs) * iterations * learner.steps_per_iteration / elapsed
                eta = (total - steps) * train_time / max(trained, 1)
                display.update({"env_steps": steps, "steps_per_second": rate, **mean}, eta)
                last = done + iterations == learner.iterations
                if chunk % cfgs[0].run.checkpoint_every == 0 or last or time.time() >= deadline:
                    for i, cfg in enumerate(cfgs):
                        meta = {"env_steps": steps, "wall_time": rows[i]["wall_time"], "config": cfg.to_dict()}
                        checkpointers[i].save(steps, _cell(state, i), meta)
                if time.time() >= deadline and not last:
                    stopped = True
                    break
        finally:
            display.close()
    finally:
        for x in (*loggers, *checkpointers):
            x.close()
    steps = driver.env_steps(state)
    out = []
    if stopped:
        console.print(f"stopped at the time limit after {steps:,} env steps; resume=true continues", highlight=False)
        results = [None] * len(cfgs)
    else:
        console.print(f"evaluating {len(cfgs)} cell(s) on {cfgs[0].run.eval_episodes} episodes each ...")
        results = group.final_evaluation(state)
    for i, w in enumerate(where):
        result = results[i]
        if result is not None:
            result.update(
                env_steps=steps,
                train_seconds=round(train_time, 2),
                setup_seconds=round(setup + compile_time, 2),
                cells_in_program=len(cfgs),
                diverged=diverged[i],
            )
            w.train_eval.write_text(json.dumps(result, indent=2) + "\n")
            curves.learning_curves([w.path], w.curves, [w.path.name])
            report.write(w.path)
        status = "diverged" if diverged[i] else ("stopped" if stopped else "finished")
        out.append(
            {
                "run_dir": str(w.path),
                "status": status,
                "env_steps": steps,
                "result": result,
                "setup_seconds": round(setup, 2),
                "compile_seconds": round(compile_time, 2),
                "train_seconds": round(train_time, 2),
            }
        )
    return out
