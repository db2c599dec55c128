"""Smoothness of a policy against the batched planners on the same configurations (thesis eq. 4.5, 4.6).

Our planners (`planners=rrt,prm`, the thesis' two) solve each of the `n_configs` rho_find
configurations from the start of its first run; with m_i the policy's mean JD over its successful
runs of configuration i,
    rho_joint     = mean_i (JD(prm_i) / m_i + JD(rrt_i) / m_i) / 2
    rho_cartesian = the same with the gripper's path length CD,
over the configurations where the policy and every planner succeeded (greater is smoother). Only envs
registered with planning problems (`mjxrl.registry`, `problems=`) can be compared.
"""

import time

import jax
import numpy as np

from envs.panda.evaluation import configuration_keys, nan_none
from planners.sampling import PlannerConfig, solve

PLAN_BATCH = 256  # planning problems per compiled call (PRM needs about 3 GB for 256)


def compare(env, problems_fn, result: dict, names: tuple[str, ...], cfg: PlannerConfig, seed: int, progress=None):
    """rho_joint and rho_cartesian of the evaluated policy (`result`, from the Panda protocol) against
    the planners `names`; their per-configuration path lengths are added to `result["per_config"]`."""
    n, r = result["n_configs"], result["repeats"]
    problem_keys, start_keys = configuration_keys(seed, n, r)
    start_keys = start_keys[::r]
    model_jd = np.array([np.nan if v is None else v for v in result["per_config"]["mean_jd"]])
    model_cd = np.array([np.nan if v is None else v for v in result["per_config"]["mean_cd"]])
    plans, tick = {}, time.perf_counter()
    for name in names:
        parts = []
        for lo in range(0, n, PLAN_BATCH):
            hi = min(n, lo + PLAN_BATCH)
            problems = problems_fn(env, problem_keys[lo:hi], start_keys[lo:hi], cfg)
            keys = jax.random.split(jax.random.fold_in(problem_keys[0], lo), hi - lo)
            parts.append(jax.device_get(solve(name, problems, keys, cfg)))
            if progress is not None:
                progress(f"{name} planning", hi, n)
        plans[name] = {k: np.concatenate([getattr(p, k) for p in parts]) for k in ("jd", "cd", "success")}
        result["per_config"][f"{name}_jd"] = nan_none(plans[name]["jd"])
        result["per_config"][f"{name}_cd"] = nan_none(plans[name]["cd"])
    both = np.isfinite(model_jd) & np.all([np.isfinite(p["jd"]) for p in plans.values()], axis=0)

    def rho(key, model):
        if not both.any():
            return None
        return float(np.mean(np.mean([p[key][both] / model[both] for p in plans.values()], axis=0)))

    return {
        "planners": list(names),
        "rho_joint": rho("jd", model_jd),
        "rho_cartesian": rho("cd", model_cd),
        "configs_compared": int(both.sum()),
        "planner_success": {k: float(p["success"].mean()) for k, p in plans.items()},
        "planner_median_jd": {
            k: float(np.nanmedian(p["jd"])) if np.isfinite(p["jd"]).any() else None for k, p in plans.items()
        },
        "seconds": round(time.perf_counter() - tick, 2),
    }
