"""Batched joint-space planners for the Panda on the shared collision model.

    from planners.sampling import PlannerConfig, make_problem, solve
    result = solve("rrtc", problems, keys, PlannerConfig())   # problems stacked along axis 0

`rrt`, `rrtc` (RRT-Connect), `prm` and `lazyprm` are written for one problem (`core.Problem`) and
batched here under one `jax.jit`: with `jax.vmap` in the `wide` layout (an accelerator's), with
`lax.map`, one problem after another, in the `loop` layout (a CPU's; `PlannerConfig.layout`); see
`core` for the shared pieces.
"""

from functools import partial

import jax

from planners.sampling.core import (
    PlannerConfig,
    Problem,
    Result,
    dense_path_free,
    env_problems,
    goal_set,
    make_problem,
    path_metrics,
)
from planners.sampling.prm import lazy_prm, prm
from planners.sampling.rrt import rrt, rrt_connect

PLANNERS = {"rrt": rrt, "rrtc": rrt_connect, "prm": prm, "lazyprm": lazy_prm}

__all__ = [
    "PLANNERS",
    "PlannerConfig",
    "Problem",
    "Result",
    "dense_path_free",
    "env_problems",
    "goal_set",
    "make_problem",
    "path_metrics",
    "solve",
]


@partial(jax.jit, static_argnames=("name", "cfg"))
def solve(name: str, problems: Problem, keys: jax.Array, cfg: PlannerConfig) -> Result:
    """Solve a batch of problems (stacked along axis 0) with planner `name`, one key per problem."""
    if name not in PLANNERS:
        raise ValueError(f"planner must be one of {', '.join(PLANNERS)}, got {name!r}")
    cfg = cfg.resolved(jax.default_backend())
    one = lambda p, k: PLANNERS[name](p, k, cfg)  # noqa: E731
    if cfg.layout == "loop":  # one problem after another: none waits for the batch's slowest
        return jax.lax.map(lambda a: one(*a), (problems, keys))
    return jax.vmap(one)(problems, keys)
