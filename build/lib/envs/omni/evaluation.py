"""The primitives' evaluation: every primitive of an `omni_primitive` env, `runs` times each.

From seeded start offsets (the env's `start_noise`), the deterministic policy drives each primitive
once per run; per primitive the mean final distance error (cm), mean final angle error (deg), their
95th percentiles and successes / runs (success: both within the env's `success_distance` and
`success_angle`), as the hierarchical navigation paper's Table 1 reports its primitives.
"""

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from envs import episodes
from envs.base import Protocol
from robots.omni import PRIMITIVE_INDEX


def _problems(env, runs: int, seed: int) -> dict:
    index = np.repeat([PRIMITIVE_INDEX[n] for n in env.primitive_names], runs)
    keys = jax.random.split(jax.random.PRNGKey(seed), index.shape[0])
    return jax.vmap(env.problem)(index, keys), keys


# A payload-conditioned policy is also measured at these payloads (mass kg, x m, y m): none, half and
# the most, at the centre, forward-left and back-right.
PAYLOAD_GRID = tuple((m, x, y) for m in (0.0, 2.5, 5.0) for x, y in ((0.0, 0.0), (0.10, 0.05), (-0.08, -0.06)))


def table(env, act: Callable, runs: int, seed: int, payload=None) -> dict:
    """{primitive: figures} over `runs` episodes each of `act(obs [B, 18]) -> [B, 3]`; a conditioned
    env's episodes carry `payload` (mass, x, y) where given, else each its drawn one."""
    problems, keys = _problems(env, runs, seed)
    if payload is not None:
        problems["payload"] = jnp.broadcast_to(jnp.asarray(payload, jnp.float32), (keys.shape[0], 3))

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
    total = settings.runs * len(env.primitive_names)
    if progress is not None:
        progress("primitive episodes", 0, total)
    rows = table(env, act, settings.runs, settings.seed)
    if progress is not None:
        progress("primitive episodes", total, total)
    return {
        "payload_mass": env.config.payload_mass,
        "runs": settings.runs,
        "success_distance": env.config.success_distance,
        "success_angle": env.config.success_angle,
        "primitives": rows,
        **_summary(rows),
        "payload_max": env.config.payload_max,
        **(_payload_grid(env, act, settings) if env.config.conditioned else {}),
    }


def _summary(rows: dict) -> dict:
    """Means over the primitives of a table, and the worst primitive."""
    r = rows.values()
    return {
        "success_rate": float(np.mean([x["success_rate"] for x in r])),
        "dist_err_cm": float(np.mean([x["dist_err_cm"] for x in r])),
        "angle_err_deg": float(np.mean([x["angle_err_deg"] for x in r])),
        "worst_dist_err_cm": float(max(x["dist_err_cm"] for x in r)),
        "worst_angle_err_deg": float(max(x["angle_err_deg"] for x in r)),
        "worst_success_rate": float(min(x["success_rate"] for x in r)),
    }


def _payload_grid(env, act: Callable, settings: Any) -> dict:
    grid = {}
    for payload in PAYLOAD_GRID:
        if payload[0] > env.config.payload_max:
            continue
        summary = _summary(table(env, act, settings.runs, settings.seed, payload))
        keep = ("success_rate", "dist_err_cm", "angle_err_deg", "worst_success_rate")
        grid[f"{payload[0]:g} kg at ({payload[1]:g}, {payload[2]:g}) m"] = {k: summary[k] for k in keep}
    return {
        "payload_grid": grid,
        "payload_grid_worst_success_rate": min(g["worst_success_rate"] for g in grid.values()),
    }


def video_starts(env, settings: Any, k: int):
    """One episode of each primitive in turn, from the evaluation's seed."""
    names = env.primitive_names
    index = np.asarray([PRIMITIVE_INDEX[names[i % len(names)]] for i in range(k)])
    keys = jax.random.split(jax.random.PRNGKey(settings.seed), k)
    return jax.vmap(env.reset_to)(jax.vmap(env.problem)(index, keys), keys)


PROTOCOL = Protocol("primitives", evaluate, video_starts)  # the navigation paper's Table 1
