"""RRT (goal-biased) and RRT-Connect in joint space, for one problem; batch with `jax.vmap`.

Trees live in fixed-capacity arrays (`nodes` configurations, parent indices, a count). Growth stops
at a solution, at `max_iters` iterations or when a tree is full.
"""

import jax
import jax.numpy as jnp

from planners.sampling.core import (
    DOF,
    Q_MAX,
    Q_MIN,
    PlannerConfig,
    Problem,
    Result,
    config_free,
    edge_free,
    finish,
    trace,
)

FAR = 1e3  # stands in for a missing goal configuration: never the nearest node


def _steer(q_from, q_to, step):
    delta = q_to - q_from
    dist = jnp.linalg.norm(delta)
    return q_from + delta * jnp.minimum(1.0, step / jnp.maximum(dist, 1e-9))


def _nearest(nodes, count, q):
    d = jnp.sum((nodes - q) ** 2, axis=-1)
    return jnp.argmin(jnp.where(jnp.arange(nodes.shape[0]) < count, d, jnp.inf))


def _goals(problem: Problem):
    return jnp.where(problem.goal_ok[:, None], problem.goals, FAR)


def rrt(problem: Problem, key: jax.Array, cfg: PlannerConfig) -> Result:
    """Goal-biased RRT: step `step` toward a uniform sample (a goal configuration with `goal_bias`);
    solved when a new node lies within `step` of a goal configuration with a free edge to it."""
    n = cfg.nodes
    goals = _goals(problem)
    nodes = jnp.zeros((n, DOF), jnp.float32).at[0].set(problem.start)
    parent = jnp.full(n, -1, jnp.int32)
    start_ok = config_free(problem.start, problem.obstacles, cfg.margin) & jnp.any(problem.goal_ok)

    def cond(s):
        i, count, _, _, done, _ = s
        return ~done & (i < cfg.max_iters) & (count < n - 1) & start_ok

    def body(s):
        i, count, nodes, parent, done, leaf = s
        k_bias, k_goal, k_rand = jax.random.split(jax.random.fold_in(key, i), 3)
        goal_pick = jax.random.categorical(k_goal, jnp.where(problem.goal_ok, 0.0, -jnp.inf))
        uniform = jax.random.uniform(k_rand, (DOF,), minval=Q_MIN, maxval=Q_MAX)
        q_rand = jnp.where(jax.random.uniform(k_bias) < cfg.goal_bias, goals[goal_pick], uniform)
        near = _nearest(nodes, count, q_rand)
        q_new = _steer(nodes[near], q_rand, cfg.step)
        free = edge_free(nodes[near], q_new, problem.obstacles, cfg, cfg.step_samples)
        nodes = jnp.where(free, nodes.at[count].set(q_new), nodes)
        parent = jnp.where(free, parent.at[count].set(near), parent)
        new = count
        count = count + free
        # connect the new node to its nearest goal configuration
        dg = jnp.linalg.norm(goals - q_new, axis=-1)
        g = jnp.argmin(dg)
        reach = free & (dg[g] <= cfg.step) & edge_free(q_new, goals[g], problem.obstacles, cfg, cfg.step_samples)
        nodes = jnp.where(reach, nodes.at[count].set(goals[g]), nodes)
        parent = jnp.where(reach, parent.at[count].set(new), parent)
        leaf = jnp.where(reach, count, leaf)
        return i + 1, count + reach, nodes, parent, reach, leaf

    init = (jnp.int32(0), jnp.int32(1), nodes, parent, jnp.bool_(False), jnp.int32(0))
    iters, count, nodes, parent, done, leaf = jax.lax.while_loop(cond, body, init)
    idx, length = trace(nodes, parent, leaf, cfg.path_capacity)
    success = done & (length <= cfg.path_capacity)
    rev = jnp.clip(length - 1 - jnp.arange(cfg.path_capacity), 0, cfg.path_capacity - 1)
    path = nodes[idx[rev]]
    return finish(problem, path, jnp.minimum(length, cfg.path_capacity), success, iters, key, cfg)


def rrt_connect(problem: Problem, key: jax.Array, cfg: PlannerConfig) -> Result:
    """RRT-Connect (Kuffner and LaValle, 2000): a tree from the start and one from the goal set,
    extended in turn toward a uniform sample; the other tree then steps greedily to the new node."""
    n = cfg.nodes
    g = problem.goals.shape[0]
    nodes = jnp.zeros((2, n, DOF), jnp.float32).at[0, 0].set(problem.start).at[1, :g].set(_goals(problem))
    parent = jnp.full((2, n), -1, jnp.int32)
    counts = jnp.array([1, g], jnp.int32)
    start_ok = config_free(problem.start, problem.obstacles, cfg.margin) & jnp.any(problem.goal_ok)

    def connect(nodes, parent, counts, b, q_target):
        """Step tree b toward q_target until it gets there, is blocked or is full."""

        def cond(c):
            _, _, counts, _, reached, blocked = c
            return ~reached & ~blocked & (counts[b] < n)

        def body(c):
            nodes, parent, counts, last, _, _ = c
            q_from = nodes[b, last]
            q_new = _steer(q_from, q_target, cfg.step)
            free = edge_free(q_from, q_new, problem.obstacles, cfg, cfg.step_samples)
            at = counts[b]
            nodes = jnp.where(free, nodes.at[b, at].set(q_new), nodes)
            parent = jnp.where(free, parent.at[b, at].set(last), parent)
            reached = free & (jnp.linalg.norm(q_new - q_target) <= 1e-6)
            return nodes, parent, counts.at[b].add(free), jnp.where(free, at, last), reached, ~free

        last = _nearest(nodes[b], counts[b], q_target)
        out = jax.lax.while_loop(cond, body, (nodes, parent, counts, last, jnp.bool_(False), jnp.bool_(False)))
        return out[:5]

    def cond(s):
        i, counts, _, _, done, _ = s
        return ~done & (i < cfg.max_iters) & jnp.all(counts < n) & start_ok

    def body(s):
        i, counts, nodes, parent, done, ends = s
        a = i % 2
        b = 1 - a
        q_rand = jax.random.uniform(jax.random.fold_in(key, i), (DOF,), minval=Q_MIN, maxval=Q_MAX)
        near = _nearest(nodes[a], counts[a], q_rand)
        q_new = _steer(nodes[a, near], q_rand, cfg.step)
        free = edge_free(nodes[a, near], q_new, problem.obstacles, cfg, cfg.step_samples)
        at = counts[a]
        nodes = jnp.where(free, nodes.at[a, at].set(q_new), nodes)
        parent = jnp.where(free, parent.at[a, at].set(near), parent)
        counts = counts.at[a].add(free)
        c_nodes, c_parent, c_counts, last, reached = connect(nodes, parent, counts, b, q_new)
        nodes = jnp.where(free, c_nodes, nodes)
        parent = jnp.where(free, c_parent, parent)
        counts = jnp.where(free, c_counts, counts)
        solved = free & reached
        # ends[0]: the meeting node in the start tree, ends[1]: in the goal tree
        meet = jnp.where(a == 0, jnp.stack([at, last]), jnp.stack([last, at]))
        return i + 1, counts, nodes, parent, solved, jnp.where(solved, meet, ends)

    init = (jnp.int32(0), counts, nodes, parent, jnp.bool_(False), jnp.zeros(2, jnp.int32))
    iters, counts, nodes, parent, done, ends = jax.lax.while_loop(cond, body, init)
    cap = cfg.path_capacity
    idx0, len0 = trace(nodes[0], parent[0], ends[0], cap)  # meeting node -> start
    idx1, len1 = trace(nodes[1], parent[1], ends[1], cap)  # meeting node -> a goal configuration
    length = len0 + len1 - 1  # the meeting configuration is in both chains
    success = done & (length <= cap)
    k = jnp.arange(cap)
    from_start = nodes[0, idx0[jnp.clip(len0 - 1 - k, 0, cap - 1)]]
    to_goal = nodes[1, idx1[jnp.clip(k - len0 + 1, 0, cap - 1)]]
    path = jnp.where((k < len0)[:, None], from_start, to_goal)
    return finish(problem, path, jnp.minimum(length, cap), success, iters, key, cfg)
