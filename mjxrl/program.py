"""Compiled programs of cells: one class for a run alone, a run of several seeds, a sweep's group and a
table's program.

A cell is one run configuration with its run directory. `plan` groups the cells whose configurations
differ only in their `seed`, in the env's traceable fields (`envs.base.Task.traceable`: for the
Panda reach task max_speed, reward, boost, step_penalty, collision_reward, collision_ends,
distance_threshold, target_range, shaping, and the scene, the horizon max_steps and clearance_obs)
and in the fields that only fix shapes (`Task.shape_fields`), under env names of one env class (the
Panda's scene envs); every other difference (algorithm, network, budget, number of envs, seeds,
devices) starts another program. A program sets its cells' shape fields alike (`Task.padded`: the
Panda's scenes padded to common obstacle rows, observed slots and horizon), which every cell's
`config.yaml` records, so a cell trained alone with it is the same run.

A `Program` lays its cells' seeds side by side as lanes: a cell of `seeds=K` holds K lanes (its seeds
seed, ..., seed + K - 1), any other cell one. With several lanes, the reset, the training chunk and the
final evaluation are one `jax.vmap` over (PRNG key, the values of the traceable fields in which the
cells differ), so a program compiles once however many cells it holds; with one lane nothing is
mapped. `devices=N` lays the state on a mesh of N devices: whole lanes on each device where N divides
their count, else each lane's batch axes (its envs, its replay buffer) split over them.
"""

import dataclasses
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

from envs import episodes
from mjxrl import config, distributed, runs
from mjxrl.errors import UsageError
from mjxrl.registry import ALGOS, ENVS

# Top-level keys that never split a program (the seed is a mapped input; the others name the run).
_PER_CELL = ("seed", "resume", "run_dir")


def traceable(cfg: config.Config) -> tuple[str, ...]:
    return tuple(getattr(ENVS.get(cfg.env_name).factory, "traceable", ()))


def signature(cfg: config.Config) -> str:
    """What the cells of one program share: the configuration less the seed, the run's name, the
    env's traceable and shape fields, and the env's name where its class is another's (a scene env)."""
    d = cfg.to_dict()
    for k in _PER_CELL:
        d.pop(k, None)
    factory = ENVS.get(cfg.env_name).factory
    for f in (*traceable(cfg), *getattr(factory, "shape_fields", ())):
        d["env"].pop(f, None)
    d["env"]["name"] = f"{factory.__module__}.{factory.__qualname__}"
    return json.dumps(d, sort_keys=True, default=str)


def plan(cfgs: list[config.Config]) -> list[list[int]]:
    """The programs of `cfgs`: lists of indices, in the order of their first cell."""
    groups: dict[str, list[int]] = {}
    for i, cfg in enumerate(cfgs):
        groups.setdefault(signature(cfg), []).append(i)
    return list(groups.values())


def _padded(cfgs: list[config.Config]) -> list[config.Config]:
    """`cfgs` with the env's shape fields set alike (`Task.padded`)."""
    factory = ENVS.get(cfgs[0].env_name).factory
    if not hasattr(factory, "padded") or len(cfgs) == 1:
        return cfgs
    envs = factory.padded([c.env for c in cfgs])
    return [c if e == c.env else dataclasses.replace(c, env=e) for c, e in zip(cfgs, envs, strict=True)]


def cell_values(env, configs: list) -> tuple[list[str], dict]:
    """(the traceable fields in which the env `configs` differ, their encoded values stacked over the
    configs: NumPy `[C, ...]` trees), what the lanes of a program of those cells read."""
    varying = [f for f in env.traceable if len({_hashable(getattr(c, f)) for c in configs}) > 1]
    stack = lambda *xs: np.stack([np.asarray(x) for x in xs])  # noqa: E731
    return varying, {f: jax.tree.map(stack, *[env.encode(f, getattr(c, f)) for c in configs]) for f in varying}


def _hashable(v):
    return json.dumps(v, sort_keys=True, default=str)


def _mesh(cfg: config.Config, learner, lanes: int):
    try:
        n = distributed.device_count(cfg.run.devices)
    except ValueError as e:
        raise UsageError(str(e)) from None
    if n == 1:
        return None
    if lanes % n and learner.num_envs % n:
        raise UsageError(
            f"devices={n} splits the lanes (seeds x cells: {lanes}) or each lane's algo.num_envs "
            f"({learner.num_envs}); neither is a multiple of {n}"
        )
    return distributed.make_mesh(n)


class Program:
    """The compiled pieces of cells that train together (see the module's docstring).

    Cell i reads `values[f]` at its lanes for every traceable field f in which the cells differ (the
    fields they share stay constants of the program)."""

    def __init__(self, cfgs: list[config.Config], env=None, learner=None):
        self.cfgs = _padded(list(cfgs))
        first = self.cfgs[0]
        if env is None:
            env, learner = runs.build(first, check=False)
        self.env, self.learner = env, learner
        self._algo = ALGOS.get(first.algo_name)
        self.seeds = first.run.seeds
        self.lanes = len(self.cfgs) * self.seeds
        self.batched = self.lanes > 1
        self.varying, per_cell = cell_values(env, [c.env for c in self.cfgs])
        self.mesh = _mesh(first, learner, self.lanes)
        values = jax.tree.map(lambda v: jnp.asarray(np.repeat(v, self.seeds, axis=0)), per_cell)
        self.values = self.place(values, state=False)
        self._train: dict[int, object] = {}

    def __len__(self) -> int:
        return len(self.cfgs)

    def check(self) -> None:
        """Refuse (one line) a cell whose problems cannot be drawn (`Task.check_satisfiable`)."""
        for i, c in enumerate(self.cfgs if self.varying else self.cfgs[:1]):
            values = jax.tree.map(lambda x, i=i: x[i * self.seeds], self.values) if self.batched else {}
            try:
                self.env_of(values).check_satisfiable()
            except ValueError as e:
                where = f"{c.run_dir}: " if len(self.cfgs) > 1 else ""
                raise UsageError(f"{where}env={c.env_name}: {e}") from None

    def learner_of(self, values: dict):
        """The learner of a lane whose env reads `values` (the program's learner when none vary)."""
        if not values:
            return self.learner
        cfg = self.cfgs[0]
        return self._algo.factory(cfg.algo, self.env.with_values(values), network=cfg.run.network)

    def env_of(self, values: dict):
        return self.env.with_values(values) if values else self.env

    # the lanes of cells

    def keys(self) -> jax.Array:
        """Seed j of a cell of `seeds=K` draws what a run alone with `seed + j` draws."""
        keys = [jax.random.PRNGKey(c.run.seed + j) for c in self.cfgs for j in range(self.seeds)]
        return jnp.stack(keys) if self.batched else keys[0]

    def cell(self, tree, i: int):
        """Cell i's part of a tree of lanes (its state, its metrics): what a run of that cell alone holds."""
        if not self.batched:
            return tree
        if self.seeds == 1:
            return jax.tree.map(lambda x: x[i], tree)
        return jax.tree.map(lambda x: x[i * self.seeds : (i + 1) * self.seeds], tree)

    def join(self, parts: list):
        """The inverse of `cell`: the program's tree of its cells' trees."""
        if not self.batched:
            return parts[0]
        if self.seeds == 1:
            return jax.tree.map(lambda *xs: jnp.stack(xs), *parts)
        return jax.tree.map(lambda *xs: jnp.concatenate(xs), *parts)

    def template(self):
        """The shapes of one cell's state (what each cell's checkpoints hold); nothing is computed."""
        return runs.template(self.learner, self.seeds)

    # compiled pieces

    def layout(self, tree, state: bool = True):
        """Each leaf's sharding on the mesh: whole lanes, or each lane's batch axes as the learner declares
        them (`Learner.batch_fields`; `state=False`: a tree of the lanes' values, none)."""
        lanes = self.lanes if self.batched else None
        batched = self.learner.batched(tree) if state else jax.tree.map(lambda _: False, tree)
        return distributed.shardings(tree, self.mesh, batched, lanes)

    def place(self, tree, state: bool = True):
        """`tree` on the mesh (a state, or with `state=False` the lanes' values), or committed to this
        process' device."""
        if self.mesh is None:
            return runs.commit(tree)
        return distributed.put(tree, self.layout(tree, state))

    def _init_fn(self):
        if not self.batched:
            return lambda keys, values: self.learner.init(keys)
        return jax.vmap(lambda k, v: self.learner_of(v).init(k))

    def init(self):
        return jax.jit(self._init_fn())(self.keys(), self.values)

    def prepare(self, iterations: int):
        """A fresh state, with the chunk of `iterations` compiled with its reset: the chunk lowered for
        the reset's traced output shapes, so that the run traces its reset once. The final evaluation
        compiles at the end, when a run gets there (compiled first, it cost every run stopped or killed
        before its end a compilation, and the default command gained nothing: benchmarks/README.md).
        On a mesh of devices: the reset alone, as `init`."""
        if self.mesh is not None:
            return self.place(jax.block_until_ready(self.init()))
        keys = self.keys()
        traced = jax.jit(self._init_fn()).trace(keys, self.values)
        chunk = self._chunk(iterations, traced.out_info).lower(traced.out_info, self.values)
        init, self._train[iterations] = traced.lower().compile(), chunk.compile()
        return self.place(jax.block_until_ready(init(keys, self.values)))

    def compiled(self, iterations: int) -> bool:
        return iterations in self._train

    def compile(self, state, iterations: int) -> float:
        """Compile the chunk of `iterations` iterations (once); the seconds it took."""
        if self.compiled(iterations):
            return 0.0
        tick = time.perf_counter()
        self._train[iterations] = self._chunk(iterations, state).lower(state, self.values).compile()
        return time.perf_counter() - tick

    def _chunk(self, iterations: int, state):
        """The jitted chunk of `iterations` iterations for states shaped as `state`."""
        if self.batched:
            fn = jax.vmap(lambda s, v: self.learner_of(v).train(s, iterations))
        else:
            fn = lambda s, v: self.learner.train(s, iterations)  # noqa: E731
        if self.mesh is None:
            return jax.jit(fn)
        layout = self.layout(state)  # one SPMD program; the state keeps its layout from chunk to chunk
        return jax.jit(fn, in_shardings=(layout, self.layout(self.values, False)), out_shardings=(layout, None))

    def train(self, state, iterations: int):
        return self._train[iterations](state, self.values)

    def _evaluation(self):
        """(the evaluation's runner(state, values), the lane each of its rows reads)."""
        cfg = self.cfgs[0]
        key, n = jax.random.PRNGKey(cfg.run.eval_seed), cfg.run.eval_episodes
        randoms = [i * self.seeds for i in range(len(self))] if self.varying else [0]
        source = np.concatenate([np.arange(self.lanes), randoms])
        is_random = jnp.asarray(np.arange(len(source)) >= self.lanes)

        def lane(s, v, random):
            env, learner = self.env_of(v), self.learner_of(v)

            def policy(obs, k):
                uniform = jax.random.uniform(k, (obs.shape[0], env.action_size), minval=-1.0, maxval=1.0)
                return jnp.where(random, uniform, learner.policy(s, obs))

            return episodes.evaluate(env, policy, key, n)

        def same_env(picked):
            """Lanes of one env (no traceable value varies): the episodes of all lanes as one batch of
            `len(source) * n` envs, each lane's policy applied to its slice; the same episodes, keys and
            actions as `lane`, with the env mapped once instead of twice (a third of the trace)."""
            env, learner, k = self.env, self.learner, len(source)

            def policy(obs, key_t):
                uniform = jax.random.uniform(key_t, (n, env.action_size), minval=-1.0, maxval=1.0)
                act = lambda s, o, random: jnp.where(random, uniform, learner.policy(s, o))  # noqa: E731
                return jax.vmap(act)(picked, obs.reshape(k, n, -1), is_random).reshape(k * n, -1)

            start = jax.vmap(env.reset)(jax.random.split(key, n))
            start = jax.tree.map(lambda x: jnp.concatenate([x] * k), start)
            final = episodes.run(env, policy, start, jax.random.fold_in(key, 1), env.episode_bound)[0]
            return jax.tree.map(lambda x: x.reshape(k, n, *x.shape[1:]), final)

        def runner(state, values):  # inside the program, so that only the leaves the policy reads are gathered
            lanes = state if self.batched else jax.tree.map(lambda x: x[None], state)
            pick = lambda x: x[source]  # noqa: E731
            if not self.varying:
                return same_env(jax.tree.map(pick, lanes))
            return jax.vmap(lane)(jax.tree.map(pick, lanes), jax.tree.map(pick, values), is_random)

        return runner, source

    def final_evaluation(self, state) -> list[dict]:
        """Each cell's `train_eval.json` content: its deterministic policy and a uniform random one on
        the same `eval_episodes` episodes of the fixed `eval_seed`. One runner: the random policy is
        one more lane of it (one per cell where values vary), so a run compiles one evaluation.

        A cell of several seeds holds the means over its seeds in `policy`, their standard
        deviations in `policy_std` and each seed's own figures in `per_seed`."""
        cfg = self.cfgs[0]
        runner, source = self._evaluation()
        values = self.values if self.batched else {}
        final = distributed.fetch(jax.jit(runner)(state, values))
        summaries = [summary(jax.tree.map(lambda x, i=i: x[i], final)) for i in range(len(source))]
        trained, random = summaries[: self.lanes], summaries[self.lanes :]
        out = []
        for i in range(len(self)):
            result = {"eval_seed": cfg.run.eval_seed, "random_policy": random[i if self.varying else 0]}
            mine = trained[i * self.seeds : (i + 1) * self.seeds]
            if self.seeds == 1:
                result["policy"] = mine[0]
            else:
                numeric = [k for k, v in mine[0].items() if isinstance(v, float)]
                nan = lambda xs: [np.nan if x is None else x for x in xs]  # noqa: E731
                result["policy"] = {
                    "seeds": self.seeds,
                    **{k: float(np.nanmean(nan([p[k] for p in mine]))) for k in numeric},
                }
                result["policy_std"] = {k: float(np.nanstd(nan([p[k] for p in mine]))) for k in numeric}
                result["per_seed"] = mine
            out.append(result)
        return out


def summary(final: dict) -> dict:
    """Means of an evaluation's per-episode metrics (`success_rate` for success)."""
    final = jax.device_get(final)
    out = {"episodes": int(final["return"].shape[0]), "mean_return": float(np.mean(final["return"]))}
    success = final["success"] > 0 if "success" in final else None
    if success is not None:
        out["success_rate"] = float(np.mean(success))
    for k, v in final.items():
        if k in ("return", "success"):
            continue
        out[f"mean_{k}"] = float(np.mean(v))
        if success is not None:
            out[f"mean_{k}_success"] = float(np.mean(v[success])) if success.any() else None
    return out
