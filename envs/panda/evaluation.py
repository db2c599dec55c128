"""The thesis' evaluation protocol of the reach task (panda-arm-rl-vs-planners-thesis, section 4.4).

    rho_find    = successes / attempts over `n_configs` configurations x `repeats` runs (thesis: 500 x 10)
    rho_collide = collisions / episodes over `safety_configs` configurations, one run each (thesis: 1000)

A configuration is what `PandaReach.sample_problem` draws (the target and the obstacles of an
episode); a run of it starts from its own start walk (the `reset_actions` random actions after home).
Both come from the fixed `seed`, so every algorithm, and every planner, sees the same configurations.
The policy acts deterministically. A collision is a step in collision under the shared collision
model (`robots.collision`); with `env.collision_ends` (the default) an episode has at most one.
"""

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from envs import episodes
from envs.base import Protocol, check_sizes


@dataclasses.dataclass(frozen=True)
class Sizes:
    """The protocol's sizes (`protocol.*` keys); the defaults are the thesis'."""

    n_configs: int = 500  # configurations of rho_find (thesis: 500)
    repeats: int = 10  # runs of each configuration (thesis: 10)
    safety_configs: int = 1000  # configurations of rho_collide, one run each (thesis: 1000)
    batch: int = 5000  # episodes per compiled call

    def __post_init__(self):
        check_sizes(self)


def configuration_keys(seed: int, n: int, repeats: int) -> tuple[jax.Array, jax.Array]:
    """(problem keys [n], start keys [n * repeats]) of the rho_find part: run j of configuration i
    starts from key i * repeats + j. The same for every policy and planner evaluated with `seed`."""
    key_find = jax.random.split(jax.random.PRNGKey(seed))[0]
    problem_keys = jax.random.split(jax.random.fold_in(key_find, 0), n)
    return problem_keys, jax.random.split(jax.random.fold_in(key_find, 1), n * repeats)


def configurations(env, seed: int, n: int, repeats: int) -> tuple[dict, jax.Array]:
    """(problems [n], start keys [n * repeats]) of the rho_find part (see `configuration_keys`)."""
    problem_keys, start_keys = configuration_keys(seed, n, repeats)
    return jax.jit(jax.vmap(env.sample_problem))(problem_keys), start_keys


_RUNNERS: dict = {}  # one jitted episode runner per env config less its traceable fields


def runner(env, act: Callable):
    """Jitted (problems [B], start keys [B]) -> final metrics [B] of one deterministic episode each.

    `act` goes in as an argument (`episodes.as_argument`): a policy carrying its weights as a
    `jax.tree_util.Partial` compiles once for every run of its shapes. So do the env's traceable
    fields (`Task.traceable`: max_speed, reward, the scene, ...): the cells of a table that differ
    only in those (and share the env's `shapes`) share one compiled runner."""
    config = env.config
    values = {f: jax.tree.map(jnp.asarray, env.encode(f, getattr(config, f))) for f in env.traceable}
    try:
        less = dataclasses.replace(config, **{f: getattr(type(config)(), f) for f in env.traceable})
        key = (type(env), less, getattr(env, "shapes", None))
        hash(key)
    except (TypeError, ValueError):  # a config that is not a plain dataclass: a runner of its own
        key = None
    jitted = _RUNNERS.get(key) if key is not None else None
    if jitted is None:

        def run(problems, keys, act, values):
            e = env.with_values(values)
            state = jax.vmap(e.reset_to)(problems, keys)
            return episodes.run(e, lambda obs, _: act(obs), state, keys[0], e.episode_bound)[0]

        jitted = jax.jit(run)
        if key is not None:
            _RUNNERS[key] = jitted
    act = episodes.as_argument(act)
    return lambda problems, keys: jitted(problems, keys, act, values)


def run_problems(run, problems: dict, start_keys: jax.Array, size: int, progress=None, axis: int = 0) -> dict:
    """`run` (from `runner`) on every (problem, start key), `size` at a time; final metrics as NumPy.

    Every call has the batch size `size` (a short one padded by repeating entries), so the episode
    runner compiles once for a whole evaluation. `axis`: the problems' episode axis (1 for lanes)."""
    n = start_keys.shape[0]
    parts = []
    if progress is not None:
        progress(0, n)
    for lo in range(0, n, size):
        hi = min(n, lo + size)
        index = jnp.arange(lo, lo + size) % n if hi - lo < size else jnp.arange(lo, hi)
        part = jax.tree.map(lambda x, index=index: jnp.take(x, index, axis=axis), problems)
        out = jax.device_get(run(part, start_keys[index]))
        parts.append({k: np.take(v, np.arange(hi - lo), axis=axis) for k, v in out.items()})
        if progress is not None:
            progress(hi, n)
    return {k: np.concatenate([p[k] for p in parts], axis=axis) for k in parts[0]}


def evaluate(env, act: Callable, sizes: Sizes, seed: int, progress=None) -> dict:
    """rho_find and rho_collide of `act(obs [B, D]) -> [B, A]` on the configurations of `seed`, with
    per-configuration figures. `progress(stage, done, total)` is called before the first batch (done
    0) and after every batch.
    """
    n, r, m = sizes.n_configs, sizes.repeats, sizes.safety_configs
    report = (lambda stage: lambda d, t: progress(stage, d, t)) if progress else (lambda stage: None)
    problems, starts = configurations(env, seed, n, r)
    repeated = jax.tree.map(lambda x: jnp.repeat(x, r, axis=0), problems)
    run, size = runner(env, act), min(sizes.batch, max(n * r, m))
    find = run_problems(run, repeated, starts, size, report("rho_find episodes"))
    safe_keys, safe_starts = safety_keys(seed, m)
    safe_problems = jax.jit(jax.vmap(env.sample_problem))(safe_keys)
    safe = run_problems(run, safe_problems, safe_starts, size, report("rho_collide episodes"))
    return figures(env.config, find, safe, n, r, m)


def safety_keys(seed: int, m: int) -> tuple[jax.Array, jax.Array]:
    """(problem keys [m], start keys [m]) of the rho_collide part."""
    key_safe = jax.random.split(jax.random.PRNGKey(seed))[1]
    return jax.random.split(jax.random.fold_in(key_safe, 0), m), jax.random.split(jax.random.fold_in(key_safe, 1), m)


def evaluate_lanes(env, policy: Callable, states, values: dict, sizes: Sizes, seed: int, progress=None) -> list[dict]:
    """`evaluate` of C trained policies at once, the cells of one program: lane c runs the deterministic
    `policy(states[c], obs)` on `env.with_values(values[c])` (its scene, reward, speed, ...), every
    lane on the configurations its own env draws from the same seed. One compiled program runs every
    lane's episodes (the weights and values its inputs), `batch` episodes a call over all lanes; the
    figures are those of `evaluate` on each cell alone (tests/test_sweeps.py)."""
    n, r, m = sizes.n_configs, sizes.repeats, sizes.safety_configs
    lanes = int(jax.tree.leaves(states)[0].shape[0])
    report = (lambda stage: lambda d, t: progress(stage, d, t)) if progress else (lambda stage: None)
    mapped = 0 if values else None  # values: {} where the lanes differ only in their weights

    def draw(keys):
        one = lambda v: jax.vmap(env.with_values(v).sample_problem if values else env.sample_problem)(keys)  # noqa: E731
        return jax.vmap(one)(values) if values else jax.tree.map(lambda x: jnp.stack([x] * lanes), one({}))

    def run(problems, keys, states, values):
        def lane(p, s, v):
            e = env.with_values(v) if values else env
            start = jax.vmap(e.reset_to)(p, keys)
            return episodes.run(e, lambda obs, _: policy(s, obs), start, keys[0], e.episode_bound)[0]

        return jax.vmap(lane, in_axes=(0, 0, mapped))(problems, states, values)

    draw, run = jax.jit(draw), jax.jit(run)
    problem_keys, starts = configuration_keys(seed, n, r)
    repeated = jax.tree.map(lambda x: jnp.repeat(x, r, axis=1), draw(problem_keys))
    size = max(1, min(sizes.batch, max(n * r, m)) // lanes)
    go = lambda problems, keys: run(problems, keys, states, values)  # noqa: E731
    find = run_problems(go, repeated, starts, size, report("rho_find episodes"), axis=1)
    safe_keys, safe_starts = safety_keys(seed, m)
    safe = run_problems(go, draw(safe_keys), safe_starts, size, report("rho_collide episodes"), axis=1)
    out = []
    for c in range(lanes):
        config = env.config if not values else _Lane(env, jax.tree.map(lambda x, c=c: x[c], values))
        out.append(figures(config, {k: v[c] for k, v in find.items()}, {k: v[c] for k, v in safe.items()}, n, r, m))
    return out


class _Lane:
    """The config of lane c as the figures read it (its traced values decoded)."""

    def __init__(self, env, values: dict):
        self._env, self._values = env, values

    def __getattr__(self, name):
        if name in self._values:
            value = np.asarray(self._values[name])
            choices = self._env.choices.get(name)
            return choices[int(value)] if choices else float(value)
        return getattr(self._env.config, name)


def figures(config, find: dict, safe: dict, n: int, r: int, m: int) -> dict:
    """The protocol's figures from the final metrics of the rho_find ([n * r]) and rho_collide ([m]) episodes."""
    success = find["success"].reshape(n, r) > 0
    jd, cd = find["jd"].reshape(n, r), find["cd"].reshape(n, r)
    found = success.any(1)
    per_jd = np.where(found, np.sum(jd * success, 1) / np.maximum(success.sum(1), 1), np.nan)
    per_cd = np.where(found, np.sum(cd * success, 1) / np.maximum(success.sum(1), 1), np.nan)
    return {
        "max_speed": config.max_speed,
        "reward": config.reward,
        "n_configs": n,
        "repeats": r,
        "safety_configs": m,
        "rho_find": float(success.mean()),
        "rho_collide": float(np.mean(safe["collisions"])),
        "collide_episodes": float(np.mean(safe["collisions"] > 0)),
        "find_collisions_per_episode": float(np.mean(find["collisions"])),
        "configs_found": float(found.mean()),
        "mean_jd_success": float(np.nanmean(per_jd)) if success.any() else None,
        "mean_cd_success": float(np.nanmean(per_cd)) if success.any() else None,
        "mean_steps_success": float(find["steps"].reshape(n, r)[success].mean()) if success.any() else None,
        "per_config": {
            "success_rate": success.mean(1).tolist(),
            "mean_jd": nan_none(per_jd),
            "mean_cd": nan_none(per_cd),
        },
    }


def video_starts(env, sizes: Sizes, seed: int, k: int):
    """The first run of each of the first `k` rho_find configurations (batched State)."""
    problem_keys, start_keys = configuration_keys(seed, sizes.n_configs, sizes.repeats)
    problems = jax.jit(jax.vmap(env.sample_problem))(problem_keys[:k])
    return jax.vmap(env.reset_to)(problems, start_keys[: k * sizes.repeats : sizes.repeats])


def nan_none(x: np.ndarray) -> list:
    return [None if not np.isfinite(v) else float(v) for v in x]


def stages(config, sizes: Sizes) -> list[tuple[str, int]]:
    return [("rho_find episodes", sizes.n_configs * sizes.repeats), ("rho_collide episodes", sizes.safety_configs)]


# (fixed seconds, seconds an episode) on a 2-core CPU, from the default `evaluate` of a Panda SAC run
# (500 x 10 rho_find episodes, 1000 rho_collide; warm: 16 and 9 s) with a first run's compilation fixed
PRIORS = {"rho_find episodes": (12.0, 0.0062), "rho_collide episodes": (0.0, 0.018)}


def work(config, sizes: Sizes) -> str:
    rho = f"{sizes.n_configs} configurations x {sizes.repeats} runs (rho_find), {sizes.safety_configs} (rho_collide)"
    return f"{rho}, in batches of {sizes.batch}"


def summary(result: dict) -> str:
    return f"rho_find {result['rho_find']:.3f}  rho_collide {result['rho_collide']:.3f}"


# thesis Tables 5.4, 5.5 (and, with the planners, smoothness 5.1-5.3)
PROTOCOL = Protocol(
    "safety", Sizes, evaluate, video_starts, stages, PRIORS, work, summary, evaluate_lanes, lambda s: s.n_configs
)
