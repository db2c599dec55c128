"""Smoothness of a policy against the batched planners on the same configurations (thesis eq. 4.5, 4.6).

Our planners (`planners=rrt,prm`, the thesis' two) solve each of the `n_configs` rho_find
configurations from the start of its first run; with m_i the policy's mean JD over its successful
runs of configuration i,
    rho_joint     = mean_i (JD(prm_i) / m_i + JD(rrt_i) / m_i) / 2
    rho_cartesian = the same with the gripper's path length CD,
over the configurations where the policy and every planner succeeded (greater is smoother). Only envs
registered with planning problems (`mjxrl.registry`, `problems=`) can be compared.
"""

import dataclasses
import hashlib
import time
from pathlib import Path

import jax
import numpy as np

from envs.panda.evaluation import configuration_keys, nan_none
from planners.sampling import PlannerConfig, batches

KEY_BLOCK = 256  # planning problems and keys are made in blocks of this many configurations
PLAN_BATCH = 256  # planning problems a compiled call at most (fewer where XLA says they need more memory)
FIELDS = ("jd", "cd", "success")
POSED = ("start", "target")  # what a kept set is checked against: its problems' starts and targets


def _problems(env, problems_fn, problem_keys, start_keys, cfg: PlannerConfig):
    """(problems, planning keys) of every configuration, made KEY_BLOCK at a time: the IK goal sets'
    order among near-equal errors depends on the batch they were computed in, so the blocks keep every
    configuration's problem and key (hence its paths) whatever batches the planners then solve."""
    n, parts = problem_keys.shape[0], []
    for lo in range(0, n, KEY_BLOCK):
        hi = min(n, lo + KEY_BLOCK)
        problems = problems_fn(env, problem_keys[lo:hi], start_keys[lo:hi], cfg)
        parts.append((problems, jax.random.split(jax.random.fold_in(problem_keys[0], lo), hi - lo)))
    return jax.tree.map(lambda *xs: jax.numpy.concatenate(xs), *parts)


def _identity(env, made_from) -> str:
    """What a set of planning problems is made from: the env's settings (less its `reward_only` fields,
    so cells apart only in the reward share their plans) and the PRNG keys. The problems themselves
    are no key: their IK goal sets come out a few ulps apart in another process on a GPU, which would
    solve the same configurations again."""
    kept = {k: v for k, v in dataclasses.asdict(env.config).items() if k not in env.reward_only}
    digest = hashlib.sha256(f"{type(env).__qualname__} {sorted(kept.items())!r}".encode())
    for leaf in jax.tree.leaves(jax.device_get(made_from)):
        digest.update(np.ascontiguousarray(leaf).tobytes())
    return digest.hexdigest()


def _close(kept, now) -> np.ndarray:
    """Per problem: whether the kept start (or target) is this one within 1e-4 (all False where the
    kept set holds other shapes: another size of the set)."""
    if kept is None or kept.shape != now.shape:
        return np.zeros(now.shape[0], bool)
    return np.isclose(kept, now, atol=1e-4).reshape(now.shape[0], -1).all(axis=1)


def _solved(name: str, problems, keys, made_of: str, cfg: PlannerConfig, plans, budget: int, progress) -> dict:
    """`solve`'s path lengths and successes of every problem, from `plans` (a directory) where it holds
    them under `made_of` (`_identity`), else solved in batches that fit `budget` bytes
    (`planners.sampling.batches`). A kept problem is used only where its start and target are this
    one's within 1e-4; the others (a change of how problems are made, or one draw of a set that came
    out otherwise on another card) are solved again, alone: each problem's paths are its own, whatever
    batch it is solved in."""
    path, posed, kept = None, {}, None
    n = int(keys.shape[0])
    again = np.ones(n, bool)
    if plans is not None:
        posed = {k: np.asarray(getattr(problems, k), np.float32) for k in POSED}
        digest = hashlib.sha256(f"{name} {cfg!r} {made_of}".encode())
        path = Path(plans) / f"{name}_{digest.hexdigest()[:24]}.npz"
        if path.is_file():
            with np.load(path) as f:
                kept = {k: f[k] for k in f.files}
            again = ~np.all([_close(kept.get(k), v) for k, v in posed.items()], axis=0)
            if not again.any():
                return {k: kept[k] for k in FIELDS}
    report = None if progress is None else (lambda done, total: progress(f"{name} planning", done, total))
    index = np.flatnonzero(again)
    part = problems if again.all() else jax.tree.map(lambda x: x[index], problems)
    result, _, _ = batches.solve_batches(name, part, keys[index], cfg, budget, PLAN_BATCH, report)
    out = {k: np.asarray(getattr(result, k)) for k in FIELDS}
    if not again.all():  # the kept paths of the others, these solved again in their places
        solved, out = out, {k: kept[k].copy() for k in FIELDS}
        for k in FIELDS:
            out[k][index] = solved[k]
    if path is not None:  # over several processes, whichever solved them (each its own cells)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{jax.process_index()}.npz")
        np.savez(tmp, **out, **posed)
        tmp.replace(path)
    return out


def compare(
    env,
    problems_fn,
    result: dict,
    names: tuple[str, ...],
    cfg: PlannerConfig,
    seed: int,
    progress=None,
    plans=None,
    memory_gb: float | None = None,
):
    """rho_joint and rho_cartesian of the evaluated policy (`result`, from the Panda protocol) against
    the planners `names`; their per-configuration path lengths are added to `result["per_config"]`.

    `plans`: a directory of solved problems, keyed by what they are made from (the env's settings
    but its reward's, the configurations' keys), the planner and its settings: the cells of a table
    that see the same configurations (every cell of a scene and speed) solve them once, and a
    continued table reads them back. `memory_gb`: a planning call's memory
    (`batches.budget_bytes`: 4 GiB on a CPU, half an accelerator's by default)."""
    n, r = result["n_configs"], result["repeats"]
    problem_keys, start_keys = configuration_keys(seed, n, r)
    if progress is not None and names:  # the goal sets' IK counts in the first planner's time
        progress(f"{names[0]} planning", 0, n)
    problems, keys = _problems(env, problems_fn, problem_keys, start_keys[::r], cfg)
    made_of = _identity(env, (problem_keys, start_keys[::r])) if plans is not None else ""
    model_jd = np.array([np.nan if v is None else v for v in result["per_config"]["mean_jd"]])
    model_cd = np.array([np.nan if v is None else v for v in result["per_config"]["mean_cd"]])
    solved, tick, budget = {}, time.perf_counter(), batches.budget_bytes(memory_gb)
    for name in names:
        solved[name] = _solved(name, problems, keys, made_of, cfg, plans, budget, progress)
        result["per_config"][f"{name}_jd"] = nan_none(solved[name]["jd"])
        result["per_config"][f"{name}_cd"] = nan_none(solved[name]["cd"])
    both = np.isfinite(model_jd) & np.all([np.isfinite(p["jd"]) for p in solved.values()], axis=0)

    def rho(key, model):
        if not both.any():
            return None
        return float(np.mean(np.mean([p[key][both] / model[both] for p in solved.values()], axis=0)))

    return {
        "planners": list(names),
        "rho_joint": rho("jd", model_jd),
        "rho_cartesian": rho("cd", model_cd),
        "configs_compared": int(both.sum()),
        "planner_success": {k: float(p["success"].mean()) for k, p in solved.items()},
        "planner_median_jd": {
            k: float(np.nanmedian(p["jd"])) if np.isfinite(p["jd"]).any() else None for k, p in solved.items()
        },
        "seconds": round(time.perf_counter() - tick, 2),
    }
