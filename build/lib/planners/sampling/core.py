"""What every joint-space planner shares: problems, results, edge checks, IK goal sets, shortcutting.

Everything here is written for one problem and batched with `jax.vmap`; loops are bounded
(`lax.while_loop` with a cap, fixed-capacity arrays with masks), so a batch of problems is one
compiled program and a planner can never hang.

A problem is a start configuration, a goal region `|g(q) - target| <= d` around a target position
and the obstacles of `robots.collision`. The goal region becomes a goal set: up to G
collision-free joint vectors whose gripper lies within the region, found by damped least squares
from many seeds (`goal_set`). Edges are straight lines in joint space, checked at configurations
no further apart than `resolution` (rad, Euclidean norm), with a safety `margin` (m).
"""

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from robots import collision, panda

Q_MIN = panda.Q_MIN.astype(np.float32)
Q_MAX = panda.Q_MAX.astype(np.float32)
DOF = 7
LAYOUTS = ("auto", "wide", "loop")
SHORTER = 1e-3  # rad: a shortcut try that shortens the path by less counts as shortening nothing
EDGE_BLOCK = 8  # the loop layout's configurations an edge check takes at a time (fastest on a 2-core CPU)


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """Settings shared by the planners; `planner.<key>=...` on the command line."""

    nodes: int = 1024  # tree capacity (RRT, RRT-Connect)
    step: float = 0.5  # rad: the RRT / RRT-Connect step h
    roadmap_nodes: int = 256  # PRM / Lazy PRM: uniform samples of the roadmap
    radius: float = 2.5  # rad: the PRM / Lazy PRM connection radius h (about 16 samples within it at 256)
    neighbours: int = 8  # PRM / Lazy PRM: edges to at most this many nearest nodes within the radius
    edge_chunk: int = 16  # PRM: roadmap vertices whose edges are checked at once (bounds memory)
    goal_bias: float = 0.05  # RRT: probability of sampling a goal configuration
    max_iters: int = 4096  # tree growth iterations (RRT, RRT-Connect); Lazy PRM search rounds / 64
    resolution: float = 0.02  # rad between checked configurations along an edge
    margin: float = 0.005  # m of clearance required of every checked configuration
    shortcut_tries: int = 128  # random shortcut attempts on the found path (0: none)
    shortcut_patience: int = 32  # stop shortcutting after this many tries in a row that shortened nothing (0: never)
    shortcut_length: float = 3.0  # rad: longest edge a shortcut may make
    path_capacity: int = 256  # waypoints a returned path can hold
    goals: int = 8  # goal configurations from IK
    ik_seeds: int = 64
    ik_iters: int = 64
    distance_threshold: float = 0.05  # m: the goal region's radius d
    layout: str = "auto"  # wide: problems vmapped, edges checked whole; loop: one problem after another,
    # edges checked EDGE_BLOCK configurations at a time up to their first hit; auto: loop on a CPU, else wide

    def __post_init__(self):
        checks = [
            (self.nodes >= 16, "planner.nodes must be >= 16", self.nodes),
            (self.roadmap_nodes >= 16, "planner.roadmap_nodes must be >= 16", self.roadmap_nodes),
            (self.edge_chunk >= 1, "planner.edge_chunk must be >= 1", self.edge_chunk),
            (self.step > 0, "planner.step must be > 0", self.step),
            (self.radius > 0, "planner.radius must be > 0", self.radius),
            (self.shortcut_length > 0, "planner.shortcut_length must be > 0", self.shortcut_length),
            (self.neighbours >= 1, "planner.neighbours must be >= 1", self.neighbours),
            (0.0 <= self.goal_bias < 1.0, "planner.goal_bias must be in [0, 1)", self.goal_bias),
            (self.max_iters >= 1, "planner.max_iters must be >= 1", self.max_iters),
            (self.resolution > 0, "planner.resolution must be > 0", self.resolution),
            (self.margin >= 0, "planner.margin must be >= 0", self.margin),
            (self.shortcut_tries >= 0, "planner.shortcut_tries must be >= 0", self.shortcut_tries),
            (self.shortcut_patience >= 0, "planner.shortcut_patience must be >= 0", self.shortcut_patience),
            (self.path_capacity >= 2, "planner.path_capacity must be >= 2", self.path_capacity),
            (self.goals >= 1, "planner.goals must be >= 1", self.goals),
            (self.ik_seeds >= self.goals, "planner.ik_seeds must be >= planner.goals", self.ik_seeds),
            (self.ik_iters >= 1, "planner.ik_iters must be >= 1", self.ik_iters),
            (self.distance_threshold > 0, "planner.distance_threshold must be > 0", self.distance_threshold),
            (self.layout in LAYOUTS, f"planner.layout must be one of {', '.join(LAYOUTS)}", self.layout),
        ]
        for ok, message, value in checks:
            if not ok:
                raise ValueError(f"{message}, got {value!r}")

    @property
    def edge_block(self) -> int:
        """Configurations an edge check takes at a time (0: the whole edge at once)."""
        return EDGE_BLOCK if self.layout == "loop" else 0

    def resolved(self, platform: str) -> "PlannerConfig":
        """This config with `auto` made `loop` on a CPU and `wide` on an accelerator."""
        if self.layout != "auto":
            return self
        return dataclasses.replace(self, layout="loop" if platform == "cpu" else "wide")

    @property
    def step_samples(self) -> int:
        """Configurations checked on an edge of length `step` (both ends included)."""
        return int(np.ceil(self.step / self.resolution)) + 1

    @property
    def radius_samples(self) -> int:
        """Configurations checked on a roadmap edge of length `radius`."""
        return int(np.ceil(self.radius / self.resolution)) + 1

    @property
    def shortcut_samples(self) -> int:
        """Configurations checked on a shortcut of length `shortcut_length`."""
        return int(np.ceil(self.shortcut_length / self.resolution)) + 1


class Problem(NamedTuple):
    """One planning query (a pytree; stack along a leading axis for a batch)."""

    start: jax.Array  # [7]
    target: jax.Array  # [3] m
    obstacles: collision.Obstacles
    goals: jax.Array  # [G, 7] goal configurations (from `goal_set`)
    goal_ok: jax.Array  # [G] which of them are valid


class Result(NamedTuple):
    """A planner's answer: the path is `path[:length]`, padded by repeating its last waypoint."""

    success: jax.Array  # [] bool
    path: jax.Array  # [P, 7]
    length: jax.Array  # [] int, waypoints
    jd: jax.Array  # [] rad: sum of joint-space steps
    cd: jax.Array  # [] m: the gripper's path length along the joint-space edges
    iterations: jax.Array  # [] int: tree iterations, or search rounds


def config_free(q: jax.Array, obstacles: collision.Obstacles, margin: float) -> jax.Array:
    return ~collision.in_collision(q, obstacles, margin)


def edge_free(q0, q1, obstacles, cfg: PlannerConfig, samples: int) -> jax.Array:
    """True when q0 -> q1 is free at every `resolution` (both ends checked); False beyond `samples`.

    In the `loop` layout the configurations are checked `EDGE_BLOCK` at a time from q0, only as many
    as the edge needs, up to the first hit (the fastest on a CPU); else all `samples` at once (one
    wide operation: the fastest under `vmap` on an accelerator). The answer is the same either way."""
    needed = jnp.ceil(jnp.linalg.norm(q1 - q0) / cfg.resolution)
    hit = lambda q: collision.in_collision(q, obstacles, cfg.margin)  # noqa: E731
    block = min(cfg.edge_block, samples)
    if block <= 0 or block >= samples:
        k = jnp.arange(samples, dtype=q0.dtype)
        t = jnp.minimum(k / jnp.maximum(needed, 1.0), 1.0)
        hits = jax.vmap(hit)(q0 + t[:, None] * (q1 - q0))
        return ~jnp.any(hits & (k <= needed)) & (needed <= samples - 1)
    offsets = jnp.arange(block, dtype=q0.dtype)
    last = jnp.minimum(needed, samples - 1)

    def cond(c):
        start, blocked = c
        return ~blocked & (start <= last)

    def body(c):
        start, _ = c
        k = start + offsets
        t = jnp.minimum(k / jnp.maximum(needed, 1.0), 1.0)
        hits = jax.vmap(hit)(q0 + t[:, None] * (q1 - q0))
        return start + block, jnp.any(hits & (k <= last))

    too_long = needed > samples - 1  # refused unchecked
    _, blocked = jax.lax.while_loop(cond, body, (jnp.zeros((), q0.dtype), too_long))
    return ~blocked


def goal_set(target, obstacles, key, cfg: PlannerConfig, hint: jax.Array | None = None):
    """(goals [G, 7], ok [G]): collision-free joint vectors with |g(q) - target| <= d / 2.

    Damped least squares on the gripper position from `ik_seeds` seeds (half about the Panda's home
    pose, half uniform in the joint box; `hint`, a known goal configuration, replaces the first),
    joint limits enforced by clipping after every step. The G best converged, collision-free
    solutions are kept.
    """
    n = cfg.ik_seeds
    k_home, k_box = jax.random.split(key)
    near = jnp.asarray(panda.HOME, jnp.float32) + jax.random.uniform(k_home, (n // 2, DOF), minval=-1.0, maxval=1.0)
    box = jax.random.uniform(k_box, (n - n // 2, DOF), minval=Q_MIN, maxval=Q_MAX)
    seeds = jnp.clip(jnp.concatenate([near, box]), Q_MIN, Q_MAX)
    if hint is not None:
        seeds = seeds.at[0].set(hint)
    position = lambda q: panda.gripper_pose(q).pos  # noqa: E731
    damping = 0.05

    def solve(q):
        def body(_, q):
            err = target - position(q)
            jac = jax.jacfwd(position)(q)  # [3, 7]
            dq = jac.T @ jnp.linalg.solve(jac @ jac.T + damping**2 * jnp.eye(3), err)
            dq = dq * jnp.minimum(1.0, 0.5 / (jnp.linalg.norm(dq) + 1e-9))  # at most 0.5 rad a step
            return jnp.clip(q + dq, Q_MIN, Q_MAX)

        q = jax.lax.fori_loop(0, cfg.ik_iters, body, q)
        return q, jnp.linalg.norm(position(q) - target)

    qs, err = jax.vmap(solve)(seeds)
    ok = (err <= 0.5 * cfg.distance_threshold) & jax.vmap(lambda q: config_free(q, obstacles, cfg.margin))(qs)
    order = jnp.argsort(jnp.where(ok, err, jnp.inf))[: cfg.goals]
    return qs[order], ok[order]


def make_problem(start, target, obstacles, key, cfg: PlannerConfig, hint=None) -> Problem:
    goals, ok = goal_set(target, obstacles, key, cfg, hint)
    return Problem(jnp.asarray(start, jnp.float32), jnp.asarray(target, jnp.float32), obstacles, goals, ok)


def path_metrics(path: jax.Array, length: jax.Array, substeps: int = 8) -> tuple[jax.Array, jax.Array]:
    """(JD, CD) of `path[:length]`: joint-space length, and the gripper's path along the edges."""
    valid = jnp.arange(path.shape[0] - 1) < length - 1
    steps = jnp.linalg.norm(path[1:] - path[:-1], axis=-1)
    jd = jnp.sum(jnp.where(valid, steps, 0.0))
    t = jnp.arange(substeps + 1, dtype=path.dtype) / substeps
    fine = path[:-1, None] + t[None, :, None] * (path[1:] - path[:-1])[:, None]  # [P-1, s+1, 7]
    g = jax.vmap(jax.vmap(lambda q: panda.gripper_pose(q).pos))(fine)
    seg = jnp.sum(jnp.linalg.norm(g[:, 1:] - g[:, :-1], axis=-1), axis=-1)
    return jd, jnp.sum(jnp.where(valid, seg, 0.0))


def trace(nodes: jax.Array, parent: jax.Array, leaf: jax.Array, capacity: int) -> tuple[jax.Array, jax.Array]:
    """(indices [capacity], count): the chain leaf, parent(leaf), ... up to a root (parent -1)."""

    def body(carry):
        k, node, out = carry
        return k + 1, parent[node], out.at[k].set(node)

    def cond(carry):
        k, node, _ = carry
        return (node >= 0) & (k < capacity)

    count, rest, out = jax.lax.while_loop(cond, body, (0, leaf, jnp.zeros(capacity, jnp.int32)))
    return out, jnp.where(rest >= 0, capacity + 1, count)  # longer than capacity: count > capacity


def finish(problem: Problem, path, length, success, iterations, key, cfg: PlannerConfig) -> Result:
    """Shortcut a found path, pad it with its last waypoint, and measure it."""
    if cfg.shortcut_tries:
        path = better_goal(problem, path, length, cfg)
        path, length = shortcut(path, length, problem.obstacles, key, cfg)
        path = better_goal(problem, path, length, cfg)
    last = path[jnp.maximum(length - 1, 0)]
    path = jnp.where((jnp.arange(path.shape[0]) < length)[:, None], path, last)
    jd, cd = path_metrics(path, length)
    nan = jnp.asarray(jnp.nan, path.dtype)
    return Result(
        success,
        path,
        jnp.where(success, length, 0),
        jnp.where(success, jd, nan),
        jnp.where(success, cd, nan),
        jnp.asarray(iterations, jnp.int32),
    )


def better_goal(problem: Problem, path, length, cfg: PlannerConfig):
    """End the path at the goal configuration nearest its last-but-one waypoint, if the edge is free."""
    before = path[jnp.maximum(length - 2, 0)]
    now = jnp.linalg.norm(path[length - 1] - before) - 1e-6
    dist = jnp.linalg.norm(problem.goals - before, axis=-1)
    edge = lambda g: edge_free(before, g, problem.obstacles, cfg, cfg.shortcut_samples)  # noqa: E731
    if cfg.edge_block:  # the loop layout: the candidates nearest first, up to the first free edge
        order = jnp.argsort(jnp.where(problem.goal_ok, dist, jnp.inf), stable=True)

        def cond(c):
            k, found = c
            g = order[jnp.minimum(k, order.shape[0] - 1)]
            return (found < 0) & (k < order.shape[0]) & problem.goal_ok[g] & (dist[g] < now)

        def body(c):
            k, _ = c
            return k + 1, jnp.where(edge(problem.goals[order[k]]), order[k], -1)

        _, found = jax.lax.while_loop(cond, body, (jnp.int32(0), jnp.int32(-1)))
        better, best = (length >= 2) & (found >= 0), jnp.maximum(found, 0)
    else:
        free = jax.vmap(edge)(problem.goals)
        cost = jnp.where(free & problem.goal_ok, dist, jnp.inf)
        best = jnp.argmin(cost)
        better = (length >= 2) & (cost[best] < now)
    return jnp.where(better, path.at[length - 1].set(problem.goals[best]), path)


def shortcut(path, length, obstacles, key, cfg: PlannerConfig):
    """Random shortcutting, `shortcut_tries` times, alternating two moves when the new edge is free:
    join two waypoints i < j - 1 (dropping those between), or join two random points on the path
    (by arc length; the points become waypoints), which cuts the corners vertex joins cannot."""
    cap = path.shape[0]
    idx = jnp.arange(cap)

    def vertices(path, length, k):
        k1, k2 = jax.random.split(k)
        i = jax.random.randint(k1, (), 0, jnp.maximum(length - 2, 1))
        j = jnp.minimum(jax.random.randint(k2, (), i + 2, jnp.maximum(length, i + 3)), length - 1)
        ok = (j > i + 1) & edge_free(path[i], path[j], obstacles, cfg, cfg.shortcut_samples)
        gap = j - i - 1
        src = jnp.where(idx <= i, idx, jnp.minimum(idx + gap, cap - 1))
        return jnp.where(ok, path[src], path), jnp.where(ok, length - gap, length)

    def points(path, length, k):
        seg = jnp.where(idx[:-1] < length - 1, jnp.linalg.norm(path[1:] - path[:-1], axis=-1), 0.0)
        ends = jnp.cumsum(seg)  # arc length at the end of each segment
        u = jnp.sort(jax.random.uniform(k, (2,)) * ends[-1])
        i, j = jnp.searchsorted(ends, u[0]), jnp.searchsorted(ends, u[1])
        i, j = jnp.minimum(i, cap - 2), jnp.minimum(j, cap - 2)

        def at(s, u):  # the point at arc length u, on segment s
            t = jnp.clip((u - (ends[s] - seg[s])) / jnp.maximum(seg[s], 1e-9), 0.0, 1.0)
            return path[s] + t * (path[s + 1] - path[s])

        a, b = at(i, u[0]), at(j, u[1])
        new_length = length + 2 - (j - i)
        ok = (j > i) & (new_length <= cap) & edge_free(a, b, obstacles, cfg, cfg.shortcut_samples)
        src = jnp.clip(jnp.where(idx <= i, idx, idx + j - i - 2), 0, cap - 1)
        out = jnp.where((idx == i + 1)[:, None], a, jnp.where((idx == i + 2)[:, None], b, path[src]))
        return jnp.where(ok, out, path), jnp.where(ok, new_length, length)

    def jd(path, length):
        return jnp.sum(jnp.where(idx[:-1] < length - 1, jnp.linalg.norm(path[1:] - path[:-1], axis=-1), 0.0))

    def cond(carry):
        t, idle, _, _ = carry
        return (t < cfg.shortcut_tries) & ((idle < cfg.shortcut_patience) | (cfg.shortcut_patience == 0))

    def body(carry):
        t, idle, path, length = carry
        new_path, new_length = jax.lax.cond(t % 2 == 0, vertices, points, path, length, jax.random.fold_in(key, t))
        gain = jd(path, length) - jd(new_path, new_length)
        return t + 1, jnp.where(gain > SHORTER, 0, idle + 1), new_path, new_length

    _, _, path, length = jax.lax.while_loop(cond, body, (jnp.int32(0), jnp.int32(0), path, length))
    return path, length


def dense_path_free(path, length, obstacles, resolution: float = 0.002, samples: int = 2048) -> jax.Array:
    """Independent re-check of `path[:length]` at a fine resolution and no margin (for validation).

    Edges are checked one after another (`lax.map`) to bound memory; map this over problems too."""
    valid = jnp.arange(path.shape[0] - 1) < length - 1

    def edge(args):
        q0, q1, use = args
        needed = jnp.ceil(jnp.linalg.norm(q1 - q0) / resolution)
        t = jnp.minimum(jnp.arange(samples) / jnp.maximum(needed, 1.0), 1.0)
        qs = q0 + t[:, None] * (q1 - q0)
        hit = jnp.any(jax.vmap(lambda q: collision.in_collision(q, obstacles))(qs)) | (needed >= samples)
        return ~use | ~hit

    free = jax.lax.map(edge, (path[:-1], path[1:], valid))
    return jnp.all(free) & ~collision.in_collision(path[0], obstacles)


def env_problems(env, problem_keys: jax.Array, start_keys: jax.Array, cfg: PlannerConfig) -> Problem:
    """Planning problems of a Panda reach env: configuration i from `env.sample_problem(problem_keys[i])`
    (target, obstacles) started where `env.reset_to` would start it with `start_keys[i]`, so planners
    and trained policies see the same episodes. The goal set is seeded with the env's own witness."""

    def one(k_problem, k_start):
        p = env.sample_problem(k_problem)
        start = env.start_configuration(k_start, p["obstacles"])
        return make_problem(start, p["target"], p["obstacles"], jax.random.fold_in(k_problem, 7), cfg, p["goal_q"])

    return jax.jit(jax.vmap(one))(problem_keys, start_keys)
