"""The primitives' evaluation: every primitive of an `omni_primitive` env, `runs` times each.

From seeded start offsets (the env's `start_noise`), the deterministic policy drives each primitive
once per run; per primitive the mean final distance error (cm), mean final angle error (deg), their
95th percentiles and successes / runs (success: both within the env's `success_distance` and
`success_angle`), as the hierarchical navigation paper's Table 1 reports its primitives.
"""

from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from envs import episodes
from envs.base import Protocol
from robots.omni import PRIMITIVE_INDEX


def _problems(env, runs: int, seed: int) -> dict:
    index = np.repeat([PRIMITIVE_INDEX[n] for n in env.primitive_names], runs)
    keys = jax.random.split(jax.random.PRNGKey(seed), index.shape[0])
    return jax.vmap(env.problem)(index, keys), keys


def table(env, act: Callable, runs: int, seed: int) -> dict:
    """{primitive: figures} over `runs` episodes each of `act(obs [B, 18]) -> [B, 3]`."""
    problems, keys = _problems(env, runs, seed)

    def run(problems, keys, act):
        state = jax.vmap(env.reset_to)(problems, keys)
        return episodes.run(env, lambda obs, _: act(obs), state, keys[0], env.episode_length)[0]

    m = jax.device_get(jax.jit(run)(problems, keys, episodes.as_argument(act)))
    out = {}
    for i, name in enumerate(env.primitive_names):
        sl = slice(i * runs, (i + 1) * runs)
        success = m["success"][sl] > 0
        out[name] = {
            "dist_err_cm": float(np.mean(m["dist_err"][sl]) * 100),
            "angle_err_deg": float(np.rad2deg(np.mean(m["angle_err"][sl]))),
            "success_rate": float(np.mean(success)),
            "successes": int(success.sum()),
            "runs": runs,
            "dist_err_cm_p95": float(np.percentile(m["dist_err"][sl], 95) * 100),
            "angle_err_deg_p95": float(np.rad2deg(np.percentile(m["angle_err"][sl], 95))),
        }
    return out


def evaluate(env, act: Callable, settings: Any, progress=None) -> dict:
    """The table of `table` with `settings.runs` runs a primitive from `settings.seed`, and its summary."""
    rows = table(env, act, settings.runs, settings.seed)
    if progress is not None:
        progress("primitive episodes", settings.runs * len(rows), settings.runs * len(rows))
    return {
        "payload_mass": env.config.payload_mass,
        "runs": settings.runs,
        "success_distance": env.config.success_distance,
        "success_angle": env.config.success_angle,
        "primitives": rows,
        "success_rate": float(np.mean([r["success_rate"] for r in rows.values()])),
    }


def video_starts(env, settings: Any, k: int):
    """One episode of each primitive in turn, from the evaluation's seed."""
    names = env.primitive_names
    index = np.asarray([PRIMITIVE_INDEX[names[i % len(names)]] for i in range(k)])
    keys = jax.random.split(jax.random.PRNGKey(settings.seed), k)
    return jax.vmap(env.reset_to)(jax.vmap(env.problem)(index, keys), keys)


PROTOCOL = Protocol("primitives", evaluate, video_starts)  # the navigation paper's Table 1
