"""Grid value iteration in plain NumPy: the reference for `planners.grid_vi` (tests and benchmark).

Its own construction of the decision process: a transition table `next[s, a]` (flat cell indices;
-1 for an invalid move), `short[s, a]` (where a slip ends) and rewards `reward[s, a]`,
`short_reward[s, a]`, built either cell by cell with Python loops (`build_loops`, small maps, the
tests' independent check) or with NumPy slicing (`build`, any size, the benchmark's peer), and value
iteration as gathers over that table (`value_iteration`). Same conventions as grid_vi: row 0 on top,
forward = column + 1, left = row - 1, the goal absorbing with value 0, walls the 4-neighbours of
occupied cells and the map's border.
"""

import numpy as np

MOVES = (  # (d_row, d_col, long) in grid_vi's action order
    (0, 1, True),
    (0, -1, True),
    (1, 0, True),
    (-1, 0, True),
    (0, 1, False),
    (0, -1, False),
    (1, 0, False),
    (-1, 0, False),
)


def _params(cfg):
    return cfg.discount, cfg.goal_reward, cfg.wall_penalty, cfg.long_bonus, cfg.step_cost, cfg.slip, cfg.long_cells


def build_loops(occupied: np.ndarray, goal: tuple[int, int], cfg):
    occ = np.asarray(occupied, bool)
    h, w = occ.shape
    _, goal_reward, wall_penalty, long_bonus, step_cost, _, long_cells = _params(cfg)

    def free(r, c):
        return 0 <= r < h and 0 <= c < w and not occ[r, c]

    def by_wall(r, c):
        return any(
            not (0 <= rr < h and 0 <= cc < w) or occ[rr, cc]
            for rr, cc in ((r, c + 1), (r, c - 1), (r + 1, c), (r - 1, c))
        )

    def arrive(r, c, long, moved):
        if not moved:
            return -step_cost
        out = -step_cost - wall_penalty * by_wall(r, c) + (long_bonus if long else 0.0)
        return out + (goal_reward if (r, c) == tuple(goal) else 0.0)

    n = h * w
    nxt = -np.ones((n, 8), int)
    short = -np.ones((n, 8), int)
    reward = np.zeros((n, 8))
    short_reward = np.zeros((n, 8))
    for r in range(h):
        for c in range(w):
            if occ[r, c]:
                continue
            for a, (dr, dc, long) in enumerate(MOVES):
                k = long_cells if long else 1
                if all(free(r + dr * i, c + dc * i) for i in range(1, k + 1)):
                    rr, cc = r + dr * k, c + dc * k
                    nxt[r * w + c, a] = rr * w + cc
                    reward[r * w + c, a] = arrive(rr, cc, long, True)
                    rs, cs = r + dr * (k - 1), c + dc * (k - 1)
                    short[r * w + c, a] = rs * w + cs
                    short_reward[r * w + c, a] = arrive(rs, cs, long and k - 1 > 1, k - 1 > 0)
    return nxt, short, reward, short_reward


def build(occupied: np.ndarray, goal: tuple[int, int], cfg):
    occ = np.asarray(occupied, bool)
    h, w = occ.shape
    _, goal_reward, wall_penalty, long_bonus, step_cost, _, long_cells = _params(cfg)
    p = long_cells + 1
    padded = np.pad(occ, p, constant_values=True)
    walls = np.zeros((h, w), bool)
    for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        walls |= padded[p + dr : p + dr + h, p + dc : p + dc + w]
    walls_p = np.pad(walls, p, constant_values=True)
    goal_map = np.zeros((h + 2 * p, w + 2 * p), bool)
    goal_map[goal[0] + p, goal[1] + p] = True
    index = np.pad(np.arange(h * w).reshape(h, w), p, constant_values=-1)
    n = h * w
    nxt, short = -np.ones((n, 8), int), -np.ones((n, 8), int)
    reward, short_reward = np.zeros((n, 8)), np.zeros((n, 8))

    def window(a, k, dr, dc):
        return a[p + dr * k : p + dr * k + h, p + dc * k : p + dc * k + w]

    for a, (dr, dc, long) in enumerate(MOVES):
        k = long_cells if long else 1
        ok = ~occ
        for i in range(1, k + 1):
            ok &= ~window(padded, i, dr, dc)
        ok = ok.reshape(-1)
        arrive = -step_cost - wall_penalty * window(walls_p, k, dr, dc) + (long_bonus if long else 0.0)
        arrive = arrive + goal_reward * window(goal_map, k, dr, dc)
        if k > 1:
            fall = -step_cost - wall_penalty * window(walls_p, k - 1, dr, dc) + (long_bonus if k - 1 > 1 else 0.0)
            fall = fall + goal_reward * window(goal_map, k - 1, dr, dc)
        else:
            fall = np.full((h, w), -step_cost)
        nxt[ok, a] = window(index, k, dr, dc).reshape(-1)[ok]
        short[ok, a] = window(index, k - 1, dr, dc).reshape(-1)[ok]
        reward[ok, a] = arrive.reshape(-1)[ok]
        short_reward[ok, a] = fall.reshape(-1)[ok]
    return nxt, short, reward, short_reward


def value_iteration(tables, occupied: np.ndarray, goal: tuple[int, int], cfg, init: np.ndarray | None = None):
    """(values [H, W], policy [H, W], iterations) by the same stopping rule as grid_vi."""
    nxt, short, reward, short_reward = tables
    occ = np.asarray(occupied, bool)
    h, w = occ.shape
    gamma, slip = cfg.discount, cfg.slip
    g = goal[0] * w + goal[1]
    valid = nxt >= 0
    nxt_safe, short_safe = np.where(valid, nxt, 0), np.where(valid, short, 0)
    live = (~occ.reshape(-1)) & valid.any(1)
    live[g] = False
    v = np.zeros(h * w) if init is None else np.where(occ.reshape(-1), 0.0, np.asarray(init, float).reshape(-1))

    def q_of(v):
        v = v.copy()
        v[g] = 0.0
        q = reward + gamma * v[nxt_safe]
        if slip > 0:
            q = (1 - slip) * q + slip * (short_reward + gamma * v[short_safe])
        return np.where(valid, q, -np.inf)

    iterations = 0
    for iterations in range(1, cfg.max_iters + 1):  # noqa: B007
        new = np.where(live, q_of(v).max(1, initial=-np.inf, where=valid), 0.0)
        residual = np.abs(new - v).max()
        v = new
        if residual < cfg.tol:
            break
    q = q_of(v)
    policy = np.where(live, np.argmax(q, 1), -1)
    return v.reshape(h, w), policy.reshape(h, w), iterations
