"""PRM and Lazy PRM in joint space, for one problem; batch with `jax.vmap`.

The roadmap: `roadmap_nodes` uniform samples in the joint box (those in collision are dropped), the start and
the goal configurations; each node is joined to its `neighbours` nearest nodes within the radius
`radius`. PRM checks every edge and runs Dijkstra from the start to the nearest goal; Lazy PRM (Bohlin
and Kavraki, 2000) checks nodes only, searches the unchecked roadmap and checks just the edges of the
shortest path found, removing the colliding ones and searching again.
"""

import dataclasses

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


def roadmap(problem: Problem, key: jax.Array, cfg: PlannerConfig):
    """(vertices [V, 7], vertex ok [V], neighbour index [V, k], neighbour ok [V, k], lengths [V, k]).

    Vertex 0 is the start, 1..G the goal configurations, the rest samples. Candidate edges join each
    vertex to its k nearest valid vertices within `radius` (not yet collision-checked)."""
    samples = jax.random.uniform(key, (cfg.roadmap_nodes, DOF), minval=Q_MIN, maxval=Q_MAX)
    verts = jnp.concatenate([problem.start[None], problem.goals, samples])
    free = jax.vmap(lambda q: config_free(q, problem.obstacles, cfg.margin))(verts)
    ok = free & jnp.concatenate([jnp.ones(1, bool), problem.goal_ok, jnp.ones(cfg.roadmap_nodes, bool)])
    d = jnp.linalg.norm(verts[:, None] - verts[None], axis=-1)
    eligible = ok[:, None] & ok[None, :] & ~jnp.eye(verts.shape[0], dtype=bool) & (d <= cfg.radius)
    k = min(cfg.neighbours, verts.shape[0] - 1)
    neg, nbr = jax.lax.top_k(jnp.where(eligible, -d, -jnp.inf), k)
    return verts, ok, nbr, jnp.isfinite(neg), -neg


def _weights(n_verts, nbr, edge_ok, lengths):
    """Dense symmetric edge lengths [V, V] (inf: no edge) from the neighbour lists."""
    rows = jnp.broadcast_to(jnp.arange(n_verts)[:, None], nbr.shape)
    w = jnp.full((n_verts, n_verts), jnp.inf).at[rows, nbr].min(jnp.where(edge_ok, lengths, jnp.inf))
    return jnp.minimum(w, w.T)


def dijkstra(w: jax.Array, source: int, is_goal: jax.Array):
    """(distance [V], parent [V], reached goal or -1): Dijkstra on dense weights, stopping at the
    first goal vertex taken from the queue (the nearest goal)."""
    v = w.shape[0]
    dist = jnp.full(v, jnp.inf).at[source].set(0.0)
    parent = jnp.full(v, -1, jnp.int32)

    def cond(s):
        dist, _, done, _, goal = s
        return (goal < 0) & jnp.any(~done & jnp.isfinite(dist))

    def body(s):
        dist, parent, done, i, _ = s
        u = jnp.argmin(jnp.where(done, jnp.inf, dist))
        through = dist[u] + w[u]
        better = (through < dist) & ~done
        dist = jnp.where(better, through, dist)
        parent = jnp.where(better, u, parent)
        return dist, parent, done.at[u].set(True), i + 1, jnp.where(is_goal[u], u, -1)

    dist, parent, _, _, goal = jax.lax.while_loop(
        cond, body, (dist, parent, jnp.zeros(v, bool), jnp.int32(0), jnp.int32(-1))
    )
    return dist, parent, goal


def _path(verts, parent, goal, cfg: PlannerConfig):
    idx, length = trace(verts, parent, jnp.maximum(goal, 0), cfg.path_capacity)
    cap = cfg.path_capacity
    rev = jnp.clip(length - 1 - jnp.arange(cap), 0, cap - 1)
    return idx[rev], length


def _is_goal(problem: Problem, ok):
    g = problem.goals.shape[0]
    return (jnp.arange(ok.shape[0]) >= 1) & (jnp.arange(ok.shape[0]) <= g) & ok


def prm(problem: Problem, key: jax.Array, cfg: PlannerConfig) -> Result:
    """PRM: every candidate edge checked, then the shortest roadmap path to a goal configuration."""
    k_map, k_short = jax.random.split(key)
    verts, ok, nbr, cand, lengths = roadmap(problem, k_map, cfg)

    whole = dataclasses.replace(cfg, layout="wide")  # thousands of edges side by side: checked whole in
    # either layout (a block-by-block loop would wait, edge beside edge, for the longest free one)

    def check(args):  # the candidate edges of one vertex
        a, ends = args
        return jax.vmap(lambda b: edge_free(a, b, problem.obstacles, whole, cfg.radius_samples))(ends)

    edge_ok = cand & jax.lax.map(check, (verts, verts[nbr]), batch_size=cfg.edge_chunk)
    w = _weights(verts.shape[0], nbr, edge_ok, lengths)
    _, parent, goal = dijkstra(w, 0, _is_goal(problem, ok))
    idx, length = _path(verts, parent, goal, cfg)
    success = (goal >= 0) & ok[0] & (length <= cfg.path_capacity)
    return finish(problem, verts[idx], jnp.minimum(length, cfg.path_capacity), success, 1, k_short, cfg)


def lazy_prm(problem: Problem, key: jax.Array, cfg: PlannerConfig) -> Result:
    """Lazy PRM: search the unchecked roadmap, check the shortest path's edges, drop the colliding
    ones and search again (at most `max_iters // 64 + 1` rounds)."""
    k_map, k_short = jax.random.split(key)
    verts, ok, nbr, cand, lengths = roadmap(problem, k_map, cfg)
    v = verts.shape[0]
    w0 = _weights(v, nbr, cand, lengths)
    is_goal = _is_goal(problem, ok)
    cap = cfg.path_capacity
    rounds = cfg.max_iters // 64 + 1

    def cond(s):
        r, _, _, done, failed, _, _ = s
        return ~done & ~failed & (r < rounds)

    def body(s):
        r, w, checked, _, _, _, _ = s
        _, parent, goal = dijkstra(w, 0, is_goal)
        idx, length = _path(verts, parent, goal, cfg)
        a, b = idx[:-1], idx[1:]
        on_path = (jnp.arange(cap - 1) < length - 1) & (goal >= 0)
        todo = on_path & ~checked[a, b]
        # the path's edges in chunks of `edge_chunk` (all 255 at once needed 67 GB for 1024 problems)
        free = jax.lax.map(
            lambda e: ~e[2] | edge_free(verts[e[0]], verts[e[1]], problem.obstacles, cfg, cfg.radius_samples),
            (a, b, todo),
            batch_size=cfg.edge_chunk,
        )
        bad = todo & ~free
        w = w.at[a, b].set(jnp.where(bad, jnp.inf, w[a, b])).at[b, a].set(jnp.where(bad, jnp.inf, w[b, a]))
        newly = todo & free
        checked = checked.at[a, b].max(newly).at[b, a].max(newly)
        done = (goal >= 0) & ~jnp.any(bad) & (length <= cap)
        return r + 1, w, checked, done, goal < 0, idx, length

    init = (
        jnp.int32(0),
        w0,
        jnp.zeros((v, v), bool),
        jnp.bool_(False),
        jnp.bool_(False),
        jnp.zeros(cap, jnp.int32),
        jnp.int32(0),
    )
    r, _, _, done, _, idx, length = jax.lax.while_loop(cond, body, init)
    success = done & ok[0]
    return finish(problem, verts[idx], jnp.minimum(length, cap), success, r, k_short, cfg)
