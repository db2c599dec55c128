"""Smoothness of a policy against the batched planners on the same configurations (thesis eq. 4.5, 4.6).

Our planners (`planners=rrt,prm`, the thesis' two) solve each of the `n_configs` rho_find
configurations from the start of its first run; with m_i the policy's mean JD over its successful
runs of configuration i,
    rho_joint     = mean_i (JD(prm_i) / m_i + JD(rrt_i) / m_i) / 2
    rho_cartesian = the same with the gripper's path length CD,
over the configurations where the policy and every planner succeeded (greater is smoother). Only envs
registered with planning problems (`mjxrl.registry`, `problems=`) can be compared.
"""

import hashlib
import time
from pathlib import Path

import jax
import numpy as np

from envs.panda.evaluation import configuration_keys, nan_none
from mjxrl import distributed
from planners.sampling import PlannerConfig, solve

PLAN_BATCH = 256  # planning problems per compiled call (PRM needs about 3 GB for 256)
FIELDS = ("jd", "cd", "success")


def _solved(name: str, problems, keys, cfg: PlannerConfig, plans) -> dict:
    """`solve`'s path lengths and successes of one batch, from `plans` (a directory) where it holds them."""
    path = None
    if plans is not None:
        digest = hashlib.sha256(f"{name} {cfg!r}".encode())
        for leaf in jax.tree.leaves(jax.device_get((problems, keys))):
            digest.update(np.ascontiguousarray(leaf).tobytes())
        path = Path(plans) / f"{name}_{digest.hexdigest()[:24]}.npz"
        if path.is_file():
            with np.load(path) as f:
                return {k: f[k] for k in FIELDS}
    result = jax.device_get(solve(name, problems, keys, cfg))
    out = {k: np.asarray(getattr(result, k)) for k in FIELDS}
    if path is not None and distributed.primary():  # over several processes, process 0 keeps them
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, **out)
        tmp.replace(path)
    return out


def compare(
    env, problems_fn, result: dict, names: tuple[str, ...], cfg: PlannerConfig, seed: int, progress=None, plans=None
):
    """rho_joint and rho_cartesian of the evaluated policy (`result`, from the Panda protocol) against
    the planners `names`; their per-configuration path lengths are added to `result["per_config"]`.

    `plans`: a directory of solved batches, keyed by the problems themselves, the planner and its
    settings: the cells of a table that see the same configurations (every cell of a scene and speed)
    solve them once, and a continued table reads them back."""
    n, r = result["n_configs"], result["repeats"]
    problem_keys, start_keys = configuration_keys(seed, n, r)
    start_keys = start_keys[::r]
    model_jd = np.array([np.nan if v is None else v for v in result["per_config"]["mean_jd"]])
    model_cd = np.array([np.nan if v is None else v for v in result["per_config"]["mean_cd"]])
    solved, tick = {}, time.perf_counter()
    for name in names:
        parts = []
        for lo in range(0, n, PLAN_BATCH):
            hi = min(n, lo + PLAN_BATCH)
            problems = problems_fn(env, problem_keys[lo:hi], start_keys[lo:hi], cfg)
            keys = jax.random.split(jax.random.fold_in(problem_keys[0], lo), hi - lo)
            parts.append(_solved(name, problems, keys, cfg, plans))
            if progress is not None:
                progress(f"{name} planning", hi, n)
        solved[name] = {k: np.concatenate([p[k] for p in parts]) for k in FIELDS}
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
