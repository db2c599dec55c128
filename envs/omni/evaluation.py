"""The primitives' evaluation: every primitive of an `omni_primitive` env, `runs` times each.

From seeded start offsets (the env's `start_noise`), the deterministic policy drives each primitive
once per run; per primitive the mean final distance error (cm), mean final angle error (deg), their
95th percentiles and successes / runs (success: both within the env's `success_distance` and
`success_angle`), as the hierarchical navigation paper's Table 1 reports its primitives. Beyond the
paper, each run's excursion: the largest distance of the base's centre, at any control step, from the
straight segment between its start and its goal (a move that swings wide may hit what navigation's
footprint check sees at every control step although it ends on the goal).
"""

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from envs import episodes
from envs.base import Protocol, check_sizes
from robots.omni import PRIMITIVE_INDEX


@dataclasses.dataclass(frozen=True)
class Sizes:
    """The protocol's sizes (`protocol.*` keys)."""

    runs: int = 100  # runs of each primitive (the paper: 100 for most, 50 for some)

    def __post_init__(self):
        check_sizes(self)


def _problems(env, runs: int, seed: int) -> dict:
    index = np.repeat([PRIMITIVE_INDEX[n] for n in env.primitive_names], runs)
    keys = jax.random.split(jax.random.PRNGKey(seed), index.shape[0])
    return jax.vmap(env.problem)(index, keys), keys


# A payload-conditioned policy is also measured at these payloads (mass kg, x m, y m): none, half and
# the most, at the centre, forward-left and back-right.
PAYLOAD_GRID = tuple((m, x, y) for m in (0.0, 2.5, 5.0) for x, y in ((0.0, 0.0), (0.10, 0.05), (-0.08, -0.06)))


def excursion(poses: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """[B] m: the largest distance of `poses` [B, T, >= 2] (x, y first) from the segment from `start`
    [B, >= 2] to `goal` [B, >= 2]."""
    a, b, p = start[:, None, :2], goal[:, None, :2], poses[..., :2]
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1).max(1)


def table(env, act: Callable, runs: int, seed: int, payload=None) -> dict:
    """{primitive: figures} over `runs` episodes each of `act(obs [B, 18]) -> [B, 3]`; a conditioned
    env's episodes carry `payload` (mass, x, y) where given, else each its drawn one."""
    problems, keys = _problems(env, runs, seed)
    if payload is not None:
        problems["payload"] = jnp.broadcast_to(jnp.asarray(payload, jnp.float32), (keys.shape[0], 3))

    def run(problems, keys, act):
        state = jax.vmap(env.reset_to)(problems, keys)
        return episodes.run(env, lambda obs, _: act(obs), state, keys[0], env.episode_length, env.poses)

    m, poses = jax.device_get(jax.jit(run)(problems, keys, episodes.as_argument(act)))
    swing = excursion(np.asarray(poses), np.asarray(problems["start"]), np.asarray(problems["goal"]))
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
            "excursion_cm": float(np.mean(swing[sl]) * 100),
            "excursion_cm_max": float(np.max(swing[sl]) * 100),
        }
    return out


def evaluate(env, act: Callable, sizes: Sizes, seed: int, progress=None) -> dict:
    """The table of `table` with `sizes.runs` runs a primitive from `seed`, and its summary (a
    conditioned env's over the payload grid too)."""
    total = sizes.runs * len(env.primitive_names)
    if progress is not None:
        progress("primitive episodes", 0, total)
    rows = table(env, act, sizes.runs, seed)
    if progress is not None:
        progress("primitive episodes", total, total)
    return {
        "payload_mass": env.config.payload_mass,
        "runs": sizes.runs,
        "success_distance": env.config.success_distance,
        "success_angle": env.config.success_angle,
        "primitives": rows,
        **_summary(rows),
        "payload_max": env.config.payload_max,
        **(_payload_grid(env, act, sizes.runs, seed, progress) if env.config.conditioned else {}),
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
        "worst_excursion_cm": float(max(x["excursion_cm_max"] for x in r)),
    }


def _grid(config) -> list[tuple[float, float, float]]:
    return [p for p in PAYLOAD_GRID if p[0] <= config.payload_max] if config.conditioned else []


def _payload_grid(env, act: Callable, runs: int, seed: int, progress=None) -> dict:
    grid, payloads = {}, _grid(env.config)
    total = runs * len(env.primitive_names) * len(payloads)
    for i, payload in enumerate(payloads):
        if progress is not None:
            progress("payload grid episodes", i * total // len(payloads), total)
        summary = _summary(table(env, act, runs, seed, payload))
        keep = ("success_rate", "dist_err_cm", "angle_err_deg", "worst_success_rate", "worst_excursion_cm")
        grid[f"{payload[0]:g} kg at ({payload[1]:g}, {payload[2]:g}) m"] = {k: summary[k] for k in keep}
    if progress is not None:
        progress("payload grid episodes", total, total)
    return {
        "payload_grid": grid,
        "payload_grid_worst_success_rate": min(g["worst_success_rate"] for g in grid.values()),
    }


def video_starts(env, sizes: Sizes, seed: int, k: int):
    """One episode of each primitive in turn, from the evaluation's seed."""
    names = env.primitive_names
    index = np.asarray([PRIMITIVE_INDEX[names[i % len(names)]] for i in range(k)])
    keys = jax.random.split(jax.random.PRNGKey(seed), k)
    return jax.vmap(env.reset_to)(jax.vmap(env.problem)(index, keys), keys)


def stages(config, sizes: Sizes) -> list[tuple[str, int]]:
    """The env's own primitives (`env.primitives`), and the payload grid of a conditioned one."""
    episodes = sizes.runs * len(config.names())
    grid = [("payload grid episodes", episodes * len(_grid(config)))] if _grid(config) else []
    return [("primitive episodes", episodes), *grid]


def work(config, sizes: Sizes) -> str:
    grid = f", and at each of {len(_grid(config))} payloads" if _grid(config) else ""
    return f"{sizes.runs} runs of each of {len(config.names())} primitives{grid}"


def summary(result: dict) -> str:
    return f"success {result['success_rate']:.3f} over {len(result['primitives'])} primitives"


# the navigation paper's Table 1
PROTOCOL = Protocol("primitives", Sizes, evaluate, video_starts, stages, {}, work, summary)
