"""Value iteration on an occupancy grid over the omni base's eight movement primitives.

The hierarchical navigation paper's upper layer. A state is a free cell (row r, column c) of a grid
of `cell` m squares; x runs along the columns (forward = c + 1) and y against the rows (left =
r - 1), so row 0 is the map's top line. The actions are the primitives forward, backward, right and
left by one cell (0.25 m) and by `long_cells` cells (1 m): a move is valid when every cell it
crosses, its destination included, is free and inside the map.

Rewards (all in `GridConfig`): `goal_reward` on reaching the goal (an absorbing state),
`-wall_penalty` for a move ending in a cell next to an occupied one (4-neighbourhood; the map's
border counts as a wall), `+long_bonus` for a long primitive, `-step_cost` for every move. The
paper's "0 elsewhere, more for 1 m primitives" becomes a step cost that long primitives pay less of:
a bonus above the step cost would let a robot earn by driving back and forth, so it is refused. With
`slip` > 0 a move falls one cell short with that probability (a one-cell move then stays put).
Iteration stops when the largest change of a value in one backup falls below `tol` (or after
`max_iters`); backups run `unroll` at a time, the residual being that of the last of them.

Everything is array shifts of the padded grid inside one `lax.while_loop`: `solve` is one jitted
call, batched over maps with `jax.vmap` (`solve_batch`), and warm-started from earlier values for
online replanning; `local_update` re-solves only a window around a change, its border held at the
previous values.
"""

import dataclasses
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from robots.omni import PRIMITIVES

# (name, d_row, d_col, long) of each primitive, in the order of `robots.omni.PRIMITIVES` (the
# policy's action indices): x (forward) along the columns, y (left) against the rows.
MOVES = tuple(
    (name, -int(np.sign(dy)), int(np.sign(dx)), max(abs(dx), abs(dy)) >= 1.0) for name, (dx, dy) in PRIMITIVES.items()
)
NAMES = tuple(m[0] for m in MOVES)


@dataclasses.dataclass(frozen=True)
class GridConfig:
    """Value iteration's rewards and stopping rule."""

    discount: float = 0.95
    goal_reward: float = 1.0
    wall_penalty: float = 0.02
    long_bonus: float = 0.01  # at most step_cost: a move never earns a net reward (see __post_init__)
    step_cost: float = 0.02
    slip: float = 0.0  # probability that a move falls one cell short
    tol: float = 1e-6
    max_iters: int = 10_000
    long_cells: int = 4  # cells of a long primitive (4 x 0.25 m = 1 m)
    unroll: int = 4  # backups per loop iteration (the residual is that of the last): fewer loop round trips

    def __post_init__(self):
        if not 0.0 < self.discount < 1.0:
            raise ValueError(f"discount must be in (0, 1), got {self.discount!r}")
        if not 0.0 <= self.slip < 1.0:
            raise ValueError(f"slip must be in [0, 1), got {self.slip!r}")
        if self.long_bonus > self.step_cost:
            raise ValueError(
                f"long_bonus ({self.long_bonus}) must not exceed step_cost ({self.step_cost}): a move with a net "
                "reward lets the robot earn by driving back and forth instead of reaching the goal"
            )
        if min(self.wall_penalty, self.long_bonus, self.step_cost) < 0:
            raise ValueError("wall_penalty, long_bonus and step_cost must be >= 0")
        if self.tol <= 0 or self.max_iters < 1 or self.long_cells < 2 or self.unroll < 1:
            raise ValueError("tol must be > 0, max_iters >= 1, long_cells >= 2 and unroll >= 1")


class Solution(NamedTuple):
    values: jax.Array  # [H, W]; 0 on occupied cells and at the goal
    policy: jax.Array  # [H, W] int32 index into MOVES; -1 where no move is valid, on walls and at the goal
    iterations: jax.Array  # [] int32
    residual: jax.Array  # [] the last iteration's largest change


def _shift(a: jax.Array, dr: int, dc: int, pad: int, fill) -> jax.Array:
    """b[r, c] = a[r + dr, c + dc], `fill` outside the map (|dr|, |dc| <= pad)."""
    h, w = a.shape
    p = jnp.pad(a, pad, constant_values=fill)
    return jax.lax.slice(p, (pad + dr, pad + dc), (pad + dr + h, pad + dc + w))


def model(occupied: jax.Array, goal: jax.Array, cfg: GridConfig):
    """Per move: validity [8, H, W], reward of arriving [8, H, W], and the same for the slip's short move."""
    occ = jnp.asarray(occupied, bool)
    pad = cfg.long_cells
    walls = jnp.zeros_like(occ)
    for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        walls = walls | _shift(occ, dr, dc, pad, True)
    h, w = occ.shape
    rows, cols = jnp.arange(h)[:, None], jnp.arange(w)[None, :]
    at_goal = (rows == goal[0]) & (cols == goal[1])

    def arrive(dr, dc, n):  # reward of a move of n cells from every cell
        r = -cfg.wall_penalty * _shift(walls, dr * n, dc * n, pad, True) - cfg.step_cost
        r = r + cfg.goal_reward * _shift(at_goal, dr * n, dc * n, pad, False)
        return r + (cfg.long_bonus if n > 1 else 0.0)

    valid, reward, short_reward = [], [], []
    for _, dr, dc, long in MOVES:
        n = cfg.long_cells if long else 1
        ok = ~occ
        for k in range(1, n + 1):
            ok = ok & ~_shift(occ, dr * k, dc * k, pad, True)
        valid.append(ok)
        reward.append(arrive(dr, dc, n))
        # falling short: n - 1 cells (0: staying put, no reward but the step's cost)
        short_reward.append(arrive(dr, dc, n - 1) if n > 1 else jnp.full(occ.shape, -cfg.step_cost))
    return jnp.stack(valid), jnp.stack(reward), jnp.stack(short_reward), at_goal


def _q(values, valid, reward, short_reward, at_goal, cfg: GridConfig):
    """Action values [8, H, W] (-inf where a move is invalid); the goal's value is 0 (absorbing)."""
    pad = cfg.long_cells
    v = jnp.where(at_goal, 0.0, values)
    qs = []
    for i, (_, dr, dc, long) in enumerate(MOVES):
        n = cfg.long_cells if long else 1
        q = reward[i] + cfg.discount * _shift(v, dr * n, dc * n, pad, 0.0)
        if cfg.slip > 0:
            q_short = short_reward[i] + cfg.discount * _shift(v, dr * (n - 1), dc * (n - 1), pad, 0.0)
            q = (1 - cfg.slip) * q + cfg.slip * q_short
        qs.append(jnp.where(valid[i], q, -jnp.inf))
    return jnp.stack(qs)


def _iterate(values, valid, reward, short_reward, at_goal, free, cfg: GridConfig, update):
    """Bellman backups on the cells in `update` until the residual is below tol."""

    def backup(v):
        q = _q(v, valid, reward, short_reward, at_goal, cfg)
        best = jnp.max(q, axis=0)
        best = jnp.where(jnp.isfinite(best) & free & ~at_goal, best, 0.0)
        return jnp.where(update, best, v)

    def cond(carry):
        _, i, res = carry
        return (res >= cfg.tol) & (i < cfg.max_iters)

    def body(carry):
        v, i, _ = carry
        for _ in range(cfg.unroll - 1):
            v = backup(v)
        new = backup(v)
        return new, i + cfg.unroll, jnp.max(jnp.abs(new - v))

    v, i, res = jax.lax.while_loop(cond, body, (values, jnp.int32(0), jnp.float32(jnp.inf)))
    return v, i, res


def _policy(values, valid, reward, short_reward, at_goal, free, cfg):
    q = _q(values, valid, reward, short_reward, at_goal, cfg)
    best = jnp.argmax(q, axis=0).astype(jnp.int32)
    return jnp.where(jnp.any(valid, axis=0) & free & ~at_goal, best, -1)


@partial(jax.jit, static_argnames=("cfg",))
def solve(occupied: jax.Array, goal: jax.Array, cfg: GridConfig = GridConfig(), init: jax.Array | None = None):
    """Values, greedy policy and iterations of one map `occupied: [H, W] bool` with `goal = (r, c)`.

    `init` ([H, W]) warm-starts the iteration (online replanning); zeros otherwise.
    """
    occ = jnp.asarray(occupied, bool)
    goal = jnp.asarray(goal, jnp.int32)
    valid, reward, short_reward, at_goal = model(occ, goal, cfg)
    free = ~occ
    v0 = jnp.zeros(occ.shape, jnp.float32) if init is None else jnp.where(free, init, 0.0).astype(jnp.float32)
    v, i, res = _iterate(v0, valid, reward, short_reward, at_goal, free, cfg, free)
    return Solution(v, _policy(v, valid, reward, short_reward, at_goal, free, cfg), i, res)


@partial(jax.jit, static_argnames=("cfg",))
def solve_batch(
    occupied: jax.Array, goals: jax.Array, cfg: GridConfig = GridConfig(), init: jax.Array | None = None
) -> Solution:
    """`solve` over a batch of maps `[B, H, W]` and goals `[B, 2]` (iterations: each map's own count);
    `init` ([B, H, W]) warm-starts every map."""
    if init is None:
        return jax.vmap(lambda o, g: solve(o, g, cfg))(occupied, goals)
    return jax.vmap(lambda o, g, v: solve(o, g, cfg, v))(occupied, goals, init)


@partial(jax.jit, static_argnames=("cfg", "window"))
def local_update(
    occupied: jax.Array,
    goal: jax.Array,
    values: jax.Array,
    center: jax.Array,
    window: int,
    cfg: GridConfig = GridConfig(),
) -> Solution:
    """Re-solve only the cells within `window` cells of `center` (r, c) after a change of `occupied`.

    Works on a (2 window + 1)-square crop with a border of `long_cells` cells held at `values` (the
    previous solution), so one iteration costs the window's size, not the map's; values outside the
    window keep their previous values. The policy is recomputed on the whole map from the result.
    """
    occ = jnp.asarray(occupied, bool)
    goal = jnp.asarray(goal, jnp.int32)
    h, w = occ.shape
    band = cfg.long_cells + 1  # a move reaches long_cells away; its destination's neighbours one further
    size_r, size_c = min(2 * (window + band) + 1, h), min(2 * (window + band) + 1, w)
    r0 = jnp.clip(center[0] - window - band, 0, h - size_r)
    c0 = jnp.clip(center[1] - window - band, 0, w - size_c)
    crop = lambda a: jax.lax.dynamic_slice(a, (r0, c0), (size_r, size_c))  # noqa: E731
    occ_c, v_c = crop(occ), crop(jnp.asarray(values, jnp.float32))
    # The crop's own model sees everything beyond its edges as outside the map. Cells within `band`
    # of an edge that lies inside the map are held at their previous values (read, never written),
    # so every updated cell's moves, and the walls next to their destinations, are the map's own.
    valid, reward, short_reward, at_goal = model(occ_c, goal - jnp.stack([r0, c0]), cfg)

    def interior(lo, size, total):
        i = jnp.arange(size)
        return ((i >= band) | (lo == 0)) & ((i < size - band) | (lo + size == total))

    update = interior(r0, size_r, h)[:, None] & interior(c0, size_c, w)[None, :] & ~occ_c
    v_c, i, res = _iterate(v_c, valid, reward, short_reward, at_goal, ~occ_c, cfg, update)
    v = jax.lax.dynamic_update_slice(jnp.asarray(values, jnp.float32), v_c, (r0, c0))
    v = jnp.where(occ, 0.0, v)
    full_valid, full_reward, full_short, full_goal = model(occ, goal, cfg)
    return Solution(v, _policy(v, full_valid, full_reward, full_short, full_goal, ~occ, cfg), i, res)


def extract_path(policy: np.ndarray, start: tuple[int, int], goal: tuple[int, int], cfg: GridConfig = GridConfig()):
    """Follow the greedy policy from `start` (deterministic moves): cells visited, moves taken.

    Stops at the goal, at a cell without a valid move, or before a cell would be visited a second time
    (the greedy policy of a goal it cannot reach goes round in a cycle); `reached` says which.
    """
    policy = np.asarray(policy)
    cell, path, moves = tuple(int(x) for x in start), [], []
    path.append(list(cell))
    seen = {cell}
    while cell != tuple(goal):
        a = int(policy[cell])
        if a < 0:
            return path, moves, False
        _, dr, dc, long = MOVES[a]
        n = cfg.long_cells if long else 1
        cell = (cell[0] + dr * n, cell[1] + dc * n)
        if cell in seen:
            return path, moves, False
        seen.add(cell)
        path.append(list(cell))
        moves.append(NAMES[a])
    return path, moves, True


def path_cost(occupied: np.ndarray, path: list, moves: list, cfg: GridConfig = GridConfig()) -> float:
    """The path's undiscounted cost: per move 1 + step_cost + wall_penalty (arriving by a wall) - long_bonus.

    With no penalty, cost or bonus it is the number of primitives, which value iteration then minimises.
    """
    occ = np.pad(np.asarray(occupied, bool), 1, constant_values=True)
    cost = 0.0
    for (r, c), name in zip(path[1:], moves, strict=True):
        wall = occ[r, c + 1] or occ[r + 2, c + 1] or occ[r + 1, c] or occ[r + 1, c + 2]
        cost += 1.0 + cfg.step_cost + cfg.wall_penalty * wall - (cfg.long_bonus if name.endswith("_1m") else 0.0)
    return cost
