"""Hierarchical navigation of the omni base, the library of `python -m mjxrl.navigate`, TMP-RL's mover
(`cell_mover`) and the navigation benchmarks.

The navigation paper's two layers, run in MJX: value iteration on the grid map (`grid_vi`) picks
the primitive for the robot's cell; the learned primitive policy (`mjxrl.primitives`, trained by
`python -m mjxrl.reproduce table=primitives`, bundled by `benchmarks/omni_primitives.py`) drives the
base there in the physics, aiming at the destination cell's centre; after each primitive the robot's
cell is re-estimated from its pose.

The base is a disc of `radius` m (the Robotino's 0.185 m, more than half a 0.25 m cell). The planner
plans on the map inflated by it (`maps.inflate`: the cells whose centre lies within the radius of an
occupied cell are closed too, so a wall closes its eight neighbours), and the footprint is checked
against the true map at every control step of the physics (`maps.disc_hits`). Obstacles the map does
not show appear on the way (`obstacles` one-cell obstacles per run, put on the run's first planned path
where they leave the goal reachable for the base); before each primitive, those within `sensing` m of
the robot are revealed, and a revealed obstacle triggers replanning (value iteration warm-started
from the previous values). Runs are batched: `n` runs, each with its own start, goal and hidden
obstacles, go in lockstep through one compiled planner call and one compiled primitive call per
step. A run ends at the goal cell (success), in collision (the footprint touches an occupied cell),
stuck (no valid primitive) or after `max_primitives`. `variant=kinematic` drives the primitives with
the drive-kinematics controller (`mjxrl.primitives.kinematic`) instead of a learned policy.

`run` writes `DIR/navigation.json`: success_rate, mean time_to_goal_s (primitives x the primitive's
duration), final_error_m (distance to the goal cell's centre), replans, replan_latency_ms (the
batched warm-started planner call), and per run the cells, primitives and outcome.
"""

import dataclasses
import functools
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from envs import episodes
from mjxrl import curves, policies, primitives, video
from mjxrl.errors import UsageError, parse_cell, required
from planners import grid_vi, maps
from robots import omni, omni_model


@dataclasses.dataclass(frozen=True)
class NavigateArgs:
    map: Path = required("FILE")  # an ASCII .txt map or a ROS map_server .yaml (see planners/maps.py)
    variant: str = "no_payload"  # a name in the primitive library, `kinematic`, or a policy bundle directory
    n: int = 1  # runs, in lockstep
    start: str | None = None  # r,c; default: the map's S mark, else a random free cell per run
    goal: str | None = None  # r,c; default: the map's G mark, else a random free cell per run
    obstacles: int = 2  # hidden one-cell obstacles per run, on its first planned path
    radius: float = omni.BASE_RADIUS  # m: the base's disc footprint; 0 checks the cell of each pose only
    sensing: float = 1.5  # m: hidden obstacles this close show before a primitive (1 m of it, the disc beyond)
    payload: str | None = None  # MASS or MASS,X,Y (kg, m): what the base carries; default: its policy's own
    max_primitives: int = 40
    seed: int = 0
    out: Path = Path("outputs/navigate")  # navigation.json (and the plot and video) go here
    plot: bool = False  # a top-down PNG of run 0
    video: bool = False  # a GIF of run 0 rendered with MuJoCo (needs MUJOCO_GL=egl)

    def __post_init__(self):
        if self.n < 1 or self.max_primitives < 1:
            raise ValueError("n and max_primitives must be >= 1")
        if self.obstacles < 0 or self.sensing < 0 or self.radius < 0:
            raise ValueError("obstacles, sensing and radius must be >= 0")
        for key in ("start", "goal"):
            if getattr(self, key) is not None:
                parse_cell(getattr(self, key), key)
        if self.payload is not None:
            parse_payload(self.payload)


def parse_payload(text: str) -> tuple[float, float, float]:
    """`MASS` or `MASS,X,Y` (kg, m on the deck) as (mass, x, y); one clear line when it makes no sense."""
    try:
        values = [float(p) for p in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in (1, 3):
        raise ValueError(f"payload must be MASS or MASS,X,Y (kg, m), got {text!r}")
    mass, x, y = values if len(values) == 3 else (values[0], 0.0, 0.0)
    if mass < 0 or (mass > 0 and (omni_model.wheel_loads(mass, (x, y)) <= 0).any()):
        raise ValueError(f"payload {text} is negative or lifts a wheel; keep it inside the wheels' triangle")
    return mass, x, y


def payload_warning(env, payload: tuple[float, float, float]) -> str | None:
    """A line saying how `payload` lies outside what `env`'s policy was trained with, or None."""
    cfg = env.config
    mass, x, y = payload
    if cfg.conditioned:
        if mass > cfg.payload_max + 1e-9 or (mass > 0 and np.hypot(x, y) > cfg.payload_reach + 1e-9):
            return (
                f"warning: payload {mass:g} kg at ({x:g}, {y:g}) m is outside the policy's trained range "
                f"(0-{cfg.payload_max:g} kg within {cfg.payload_reach:g} m of the centre)"
            )
        return None
    own = (cfg.payload_mass, cfg.payload_x, cfg.payload_y) if cfg.payload_mass > 0 else (0.0, 0.0, 0.0)
    if np.allclose(own, payload if mass > 0 else (0.0, 0.0, 0.0)):
        return None
    trained = f"{own[0]:g} kg at ({own[1]:g}, {own[2]:g}) m" if own[0] > 0 else "no payload"
    return f"warning: the policy was trained with {trained}; the base carries {mass:g} kg at ({x:g}, {y:g}) m here"


def _endpoints(m: maps.Map, args: NavigateArgs, rng: np.random.Generator, n: int):
    """Starts and goals [n, 2]: the given cells (or the map's S/G marks), else random cells the base can
    stand in, each goal reachable from its start on the map inflated by the base's radius."""
    blocked = maps.inflate(m, m.occupied, args.radius)
    h, w = m.occupied.shape
    fixed = {}
    for key, mark in (("start", "S"), ("goal", "G")):
        given = getattr(args, key)
        cell = parse_cell(given, key) if given is not None else m.marks.get(mark)
        if cell is not None:
            r, c = cell
            if not (0 <= r < h and 0 <= c < w) or m.occupied[r, c]:
                raise UsageError(f"{key} {r},{c} is outside the {h} x {w} map or occupied")
            if blocked[r, c]:
                raise UsageError(
                    f"{key} {r},{c} is within the base's radius ({args.radius} m) of an obstacle; "
                    f"pick a cell at least two cells from any '#'"
                )
            fixed[key] = (r, c)
    if "start" in fixed and "goal" in fixed and not maps.reachable(blocked, fixed["start"])[fixed["goal"]]:
        raise UsageError(f"goal {fixed['goal']} cannot be reached from start {fixed['start']} by the base")
    free = [tuple(c) for c in np.argwhere(~blocked)]
    if not free:
        raise UsageError(
            f"no start and goal cells connected for the base on map {args.map}: no cell is {args.radius} m "
            "from every obstacle"
        )
    starts, goals = [], []
    for _ in range(n):
        for _ in range(1000):
            start = fixed.get("start") or free[rng.integers(len(free))]
            region = maps.reachable(blocked, start)
            region[start] = False
            if "goal" in fixed:
                goal = fixed["goal"] if region[fixed["goal"]] else None
            else:
                cells = np.argwhere(region)
                goal = tuple(cells[rng.integers(len(cells))]) if len(cells) else None
            if goal is not None:
                break
        else:
            raise UsageError(f"no start and goal cells connected for the base on map {args.map}")
        starts.append(start)
        goals.append(goal)
    return np.array(starts), np.array(goals)


def place_obstacles(m: maps.Map, policy, start, goal, count, rng, cfg, radius=omni.BASE_RADIUS) -> np.ndarray:
    """`count` hidden one-cell obstacles on the first planned path (not its first two cells nor the goal),
    each where the goal stays reachable from the start for a base of `radius` (fewer where no such cell is)."""
    hidden = np.zeros_like(m.occupied)
    path, _, _ = grid_vi.extract_path(policy, tuple(start), tuple(goal), cfg)
    cells = []
    for (r0, c0), (r1, c1) in zip(path[:-1], path[1:], strict=True):  # every cell the path crosses
        n = abs(r1 - r0) + abs(c1 - c0)
        cells += [(r0 + (r1 - r0) // n * k, c0 + (c1 - c0) // n * k) for k in range(1, n + 1)]
    cells = [c for c in cells[2:-1] if c != tuple(goal)]
    placed = 0
    for i in rng.permutation(len(cells)):
        if placed == count:
            break
        trial = hidden.copy()
        trial[cells[i]] = True
        blocked = maps.inflate(m, m.occupied | trial, radius)
        if not blocked[tuple(start)] and maps.reachable(blocked, tuple(start))[tuple(goal)]:
            hidden, placed = trial, placed + 1
    return hidden


def draw_runs(m: maps.Map, args: NavigateArgs, cfg: grid_vi.GridConfig):
    """(starts [n, 2], goals [n, 2], hidden [n, H, W]) of `args.n` runs, from `args.seed` alone: the
    same runs for every controller."""
    rng = np.random.default_rng(args.seed)
    starts, goals = _endpoints(m, args, rng, args.n)
    plan_map = maps.inflate(m, m.occupied, args.radius)
    first = grid_vi.solve_batch(jnp.asarray(np.repeat(plan_map[None], args.n, 0)), jnp.asarray(goals, jnp.int32), cfg)
    hidden = [
        place_obstacles(m, np.asarray(first.policy[i]), starts[i], goals[i], args.obstacles, rng, cfg, args.radius)
        for i in range(args.n)
    ]
    return starts, goals, np.stack(hidden)


def _plan_map(m: maps.Map, known: np.ndarray, radius: float) -> np.ndarray:
    return maps.inflate(m, known, radius)


def _standing_cell(m: maps.Map, blocked: np.ndarray, xy) -> tuple[int, int]:
    """The cell the base stands in; where its pose lies in a cell the plan closed (its footprint clear of
    the true map), the nearest open cell of the 3 x 3 around it, so that the plan goes on from there."""
    r, c = maps.world_to_cell(m, xy)
    h, w = blocked.shape
    if not blocked[r, c]:
        return r, c
    near = [
        (np.hypot(*np.subtract(maps.cell_center(m, (rr, cc)), xy)), (rr, cc))
        for rr in range(r - 1, r + 2)
        for cc in range(c - 1, c + 2)
        if 0 <= rr < h and 0 <= cc < w and not blocked[rr, cc]
    ]
    return min(near)[1] if near else (r, c)


def _pieces(count: int, most: int, least: int = 16) -> list[tuple[int, int]]:
    """(offset, size) of the calls that drive `count` of a batch of `most` lanes: sizes that are powers
    of two, the binary digits of `count` down to `least` (the rest one piece of `least`, padded), or
    the whole batch in one call where that is no more lanes."""
    out, at = [], 0
    while at < count:
        size = max(1 << ((count - at).bit_length() - 1), least)
        out.append((at, size))
        at += size
    return out if at < most else [(0, most)]


OUTCOMES = ("success", "collision", "stuck", "timeout")  # how a run ends
_MOVE_STEP = np.array([(mv[1], mv[2]) for mv in grid_vi.MOVES])  # a move's cell step (rows, columns)
_MOVE_LONG = np.array([mv[3] for mv in grid_vi.MOVES])  # whether it goes `long_cells` cells


def make_executor(env, act, payload=None):
    """Jitted: (primitive [B], pose [B, 3], goal [B, 3]) -> (final pose [B, 3], poses per control step [B, T, 3]);
    with `payload` (mass, x, y) the base carries it in the physics (observed by a conditioned policy)."""

    def run(primitive, pose, goal):
        problems = {"primitive": primitive, "start": pose, "goal": goal}
        if payload is not None:
            problems["payload"] = jnp.broadcast_to(jnp.asarray(payload, jnp.float32), (primitive.shape[0], 3))
        keys = jax.random.split(jax.random.PRNGKey(0), primitive.shape[0])
        state = jax.vmap(env.reset_to)(problems, keys)
        _, poses = episodes.run(env, lambda obs, _: act(obs), state, keys[0], env.episode_length, env.poses)
        return poses[:, -1], poses

    jitted = jax.jit(run)
    devices = jax.local_devices()
    if len(devices) == 1:
        return jitted
    # several local devices (GPUs, or a CPU's cores as host devices): the lanes split over them
    lanes = jax.sharding.NamedSharding(
        jax.sharding.Mesh(np.array(devices), ("lanes",)), jax.sharding.PartitionSpec("lanes")
    )

    def spread(primitive, pose, goal):
        if primitive.shape[0] % len(devices):
            return jitted(primitive, pose, goal)
        return jitted(*jax.device_put((primitive, pose, goal), lanes))

    return spread


def programs(env, act, cfg, payload=None):
    """The two compiled calls a navigation makes, (execute, solve); pass them to `navigate` to reuse
    them (and their compilations) across calls of the same batch size."""
    return make_executor(env, act, payload), jax.jit(lambda o, g, v: grid_vi.solve_batch(o, g, cfg, v))


@dataclasses.dataclass
class _Navigator:
    """The runs of one `navigate` call in lockstep, in the steps of a primitive: `sense` (hidden
    obstacles in range become known), `replan` (value iteration warm-started on what changed), `drive`
    (every live run's primitive in MJX, its footprint checked at every control step), `record`."""

    m: maps.Map
    env: Any
    goals: np.ndarray
    hidden: np.ndarray
    cfg: grid_vi.GridConfig
    sensing: float
    radius: float
    execute: Any
    solve: Any
    known: np.ndarray = None
    truth: np.ndarray = None
    blocked: np.ndarray = None
    sol: Any = None
    pose: np.ndarray = None
    cell: np.ndarray = None
    status: np.ndarray = None
    runs: list = dataclasses.field(default_factory=list)
    replans: np.ndarray = None
    replan_ms: list = dataclasses.field(default_factory=list)
    first_solve_s: float = 0.0
    world: np.ndarray = None  # every cell's centre (m), for the sensing range
    given: tuple | None = None  # (blocked [n, H, W], policy [n, H, W]) solved before, for maps known whole

    @functools.cached_property
    def goal_cells(self) -> jax.Array:  # the goals as the planner takes them, made once
        return jnp.asarray(self.goals, jnp.int32)

    def centers(self, cells) -> np.ndarray:
        return np.array([maps.cell_center(self.m, tuple(c)) for c in cells])

    def start(self, starts: np.ndarray, start_offsets) -> None:
        n, (h, w) = starts.shape[0], self.m.occupied.shape
        self.known = np.repeat(self.m.occupied[None], n, 0)
        self.truth = self.known | self.hidden
        tick = time.perf_counter()
        if self.given is not None:  # nothing hidden: the plans of the map as it is, solved before
            self.blocked, policy = self.given
            self.sol = grid_vi.Solution(None, policy, None, None)
        else:
            self.blocked = _plan_map(self.m, self.known, self.radius)  # what the planner plans on, renewed
            zeros = jnp.zeros((n, h, w), jnp.float32)
            self.sol = jax.block_until_ready(self.solve(jnp.asarray(self.blocked), self.goal_cells, zeros))
        self.first_solve_s = time.perf_counter() - tick
        self.pose = np.concatenate([self.centers(starts), np.zeros((n, 1))], 1)
        if start_offsets is not None:
            self.pose = self.pose + np.asarray(start_offsets, self.pose.dtype)
        self.cell = starts.copy()
        self.status = np.array(["running"] * n, dtype=object)
        self.runs = [
            {"cells": [self.cell[i].tolist()], "primitives": [], "poses": [self.pose[i].tolist()]} for i in range(n)
        ]
        self.replans = np.zeros(n, int)
        rr, cc = np.nonzero(np.ones((h, w), bool))
        self.world = self.centers(np.stack([rr, cc], 1)).reshape(h, w, 2)

    def sense(self, live: np.ndarray) -> np.ndarray:
        """Before each primitive: the hidden obstacles within range become known; which runs changed."""
        changed = np.zeros(len(live), bool)
        if self.sensing <= 0 or not self.hidden.any():
            return changed
        for i in np.nonzero(live)[0]:
            new = self.hidden[i] & (np.linalg.norm(self.world - self.pose[i, :2], axis=-1) <= self.sensing)
            new &= ~self.known[i]
            if new.any():
                self.known[i] |= new
                changed[i] = True
        return changed

    def replan(self, changed: np.ndarray) -> None:
        self.replans += changed
        tick = time.perf_counter()
        self.blocked = _plan_map(self.m, self.known, self.radius)
        self.sol = jax.block_until_ready(self.solve(jnp.asarray(self.blocked), self.goal_cells, self.sol.values))
        self.replan_ms.append((time.perf_counter() - tick) * 1e3)

    def drive(self, live: np.ndarray) -> None:
        """Every live run's next primitive, as the policy of its cell says, executed in the physics."""
        n, (h, w) = len(live), self.m.occupied.shape
        moves = np.asarray(self.sol.policy)[np.arange(n), self.cell[:, 0], self.cell[:, 1]]
        stuck = live & (moves < 0)
        self.status[stuck] = "stuck"
        live &= ~stuck
        moves = np.maximum(moves, 0)
        step = _MOVE_STEP[moves]
        length = np.where(_MOVE_LONG[moves], self.cfg.long_cells, 1)
        dest = np.clip(self.cell + step * length[:, None], 0, [h - 1, w - 1])
        target = np.concatenate([self.centers(dest), np.zeros((n, 1))], 1)
        # only the live runs move, in pieces of powers of two (one compilation a size; 300 live runs drive
        # as 256 + 32 + 16, 4 of them padding), so that the runs that have ended drive nothing
        which = np.nonzero(live)[0]
        if not len(which):
            return
        finals, traces = [], []
        for at, size in _pieces(len(which), n):
            part = which[at : at + size]
            lanes = np.concatenate([part, np.repeat(part[:1], size - len(part))])
            # a move's index is its primitive's: grid_vi.MOVES follows robots.omni.PRIMITIVES
            final, poses = self.execute(
                jnp.asarray(moves[lanes], jnp.int32),
                jnp.asarray(self.pose[lanes], jnp.float32),
                jnp.asarray(target[lanes], jnp.float32),
            )
            finals.append(np.asarray(final)[: len(part)])
            traces.append(np.asarray(poses)[: len(part)])
        self.record(which, moves[which], np.concatenate(finals), np.concatenate(traces))

    def record(self, which: np.ndarray, moves: np.ndarray, final: np.ndarray, poses: np.ndarray) -> None:
        """The primitives of runs `which` kept (their final poses [k, 3], poses per control step [k, T, 3]);
        a control step whose footprint touches the true map ends its run."""
        h, w = self.m.occupied.shape
        trail = maps.world_to_cells(self.m, poses[..., :2])
        inside = (trail[..., 0] >= 0) & (trail[..., 0] < h) & (trail[..., 1] >= 0) & (trail[..., 1] < w)
        hits = ~inside | maps.disc_hits(self.m, self.truth[which], poses[..., :2], self.radius)
        for j, i in enumerate(which):
            run, hit = self.runs[i], hits[j]
            run["primitives"].append(grid_vi.NAMES[moves[j]])
            run["poses"] += poses[j].tolist()
            if hit.any():
                self.status[i] = "collision"
                # where it hit: the pose of the first control step in an occupied cell
                run["collision_at"] = len(run["poses"]) - len(hit) + int(np.argmax(hit))
                continue
            self.pose[i] = final[j]
            self.cell[i] = _standing_cell(self.m, self.blocked[i], final[j, :2])
            run["cells"].append(self.cell[i].tolist())
            if tuple(self.cell[i]) == tuple(self.goals[i]):
                self.status[i] = "success"

    def summary(self, starts: np.ndarray) -> dict:
        self.status[self.status == "running"] = "timeout"
        goal_xy, status, runs = self.centers(self.goals), self.status, self.runs
        for i, run in enumerate(runs):
            run.update(
                outcome=str(status[i]),
                replans=int(self.replans[i]),
                final_error_m=float(np.linalg.norm(self.pose[i, :2] - goal_xy[i])),
                time_to_goal_s=len(run["primitives"]) * self.env.episode_length * self.env.dt
                if status[i] == "success"
                else None,
                start=starts[i].tolist(),
                goal=self.goals[i].tolist(),
                hidden=np.argwhere(self.hidden[i]).tolist(),
            )
        ok = np.nonzero(status == "success")[0]
        return {
            "runs": len(runs),
            "success_rate": float(len(ok) / len(runs)),
            "outcomes": {k: int((status == k).sum()) for k in OUTCOMES},
            "time_to_goal_s": float(np.mean([runs[i]["time_to_goal_s"] for i in ok])) if len(ok) else None,
            "final_error_m": float(np.mean([runs[i]["final_error_m"] for i in ok])) if len(ok) else None,
            "replans_per_run": float(self.replans.mean()),
            "replan_latency_ms": float(np.mean(self.replan_ms)) if self.replan_ms else None,
            "first_solve_ms_with_compile": self.first_solve_s * 1e3,
            "per_run": runs,
        }


def navigate(
    m: maps.Map,
    act,
    env,
    starts,
    goals,
    hidden,
    cfg,
    *,
    sensing: float,
    max_primitives: int,
    radius: float = omni.BASE_RADIUS,
    payload=None,
    start_offsets=None,
    compiled=None,
    given=None,
) -> dict:
    """Run len(starts) navigations in lockstep; per run its record, and the batch's timings.
    `start_offsets` [n, 3] (m, m, rad) move each start pose from its cell's centre (heading 0);
    `compiled` is `programs(env, act, cfg, payload)`, built here when not given; `given` (blocked
    [n, H, W], policy [n, H, W]) the plans of runs that hide nothing, solved before (`cell_mover`)."""
    execute, solve = compiled or programs(env, act, cfg, payload)
    nav = _Navigator(m, env, goals, hidden, cfg, sensing, radius, execute, solve, given=given)
    nav.start(starts, start_offsets)
    for _ in range(max_primitives):
        live = nav.status == "running"
        if not live.any():
            break
        changed = nav.sense(live)
        if changed.any():
            nav.replan(changed)
        nav.drive(live)
    return nav.summary(starts)


def cell_mover(m: maps.Map, env, act, cfg, batch: int, max_primitives: int, radius=omni.BASE_RADIUS, noise=0.0):
    """Moves between cells in the physics, `batch` at a time through one compilation:
    `move(starts [k, 2], goals [k, 2], rng) -> (primitives [k], outcomes [k])`, each move a navigation
    from its start cell's centre (offset by U(-noise, noise) in x, y (m) and heading (rad), drawn from
    `rng`) to its goal cell on the map as it is (nothing hidden); the primitives it drove, and its
    outcome (success, collision, stuck or timeout after `max_primitives`). The map never changes, so
    each goal's value iteration is solved once, the first time a move asks for it, and kept."""
    compiled = programs(env, act, cfg)
    nothing = np.zeros((batch, *m.occupied.shape), bool)
    blocked = _plan_map(m, m.occupied[None], radius)[0]
    policies: dict = {}  # goal cell -> its policy on the map

    def plans(goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        new = sorted({tuple(g) for g in goals.tolist()} - policies.keys())
        if new:  # solved as a batch of a power of two (few compilations)
            size = 1 << (len(new) - 1).bit_length()
            cells = np.array(new + [new[0]] * (size - len(new)), np.int32)
            maps_ = jnp.asarray(np.repeat(blocked[None], size, 0))
            sol = compiled[1](maps_, jnp.asarray(cells), jnp.zeros((size, *blocked.shape), jnp.float32))
            policy = np.asarray(sol.policy)
            policies.update({goal: policy[k] for k, goal in enumerate(new)})
        policy = np.stack([policies[tuple(g)] for g in goals.tolist()])
        return np.broadcast_to(blocked, (len(goals), *blocked.shape)), policy

    def move(starts, goals, rng):
        starts, goals = np.asarray(starts, int).reshape(-1, 2), np.asarray(goals, int).reshape(-1, 2)
        count, outcomes = [], []
        for i in range(0, len(starts), batch):
            s, g = starts[i : i + batch], goals[i : i + batch]
            k = len(s)
            s, g = (np.concatenate([a, np.repeat(a[:1], batch - k, 0)]) for a in (s, g))  # one shape, one compile
            offsets = rng.uniform(-1.0, 1.0, (batch, 3)) * noise
            res = navigate(
                m,
                act,
                env,
                s,
                g,
                nothing,
                cfg,
                sensing=0.0,
                max_primitives=max_primitives,
                radius=radius,
                start_offsets=offsets,
                compiled=compiled,
                given=plans(g),
            )
            count += [len(r["primitives"]) for r in res["per_run"][:k]]
            outcomes += [r["outcome"] for r in res["per_run"][:k]]
        return np.array(count, int), np.array(outcomes, object)

    return move


def run(args: NavigateArgs, cfg: grid_vi.GridConfig, warn: Callable[[str], None] | None = None) -> dict:
    """Navigate `args.n` runs on `args.map` with the primitives of `args.variant`; the result, also
    written to `args.out/navigation.json` (with `plot`, `video`: a PNG and a GIF of run 0 beside it).
    It prints nothing: what the input makes doubtful is in the result's `warnings`, and passed to `warn`
    as soon as it is known (the command prints it there, before the work)."""
    warnings: list[str] = []

    def said(text: str) -> None:
        warnings.append(text)
        if warn is not None:
            warn(text)

    try:
        m = maps.load(args.map)
    except maps.MapError as e:
        raise UsageError(str(e)) from None
    env, act, source = _primitives(args.variant)
    payload = parse_payload(args.payload) if args.payload is not None else None
    if payload is not None and (warning := payload_warning(env, payload)):
        said(warning)
    starts, goals, hidden = draw_runs(m, args, cfg)
    placed = hidden.reshape(len(hidden), -1).sum(axis=1)
    if placed.max() < args.obstacles:  # no run has the count asked (some runs short of it: the summary says)
        said(
            f"warning: obstacles={args.obstacles} but only {placed.min()}-{placed.max()} fit a run's first path "
            "where the goal stays reachable; navigation.json records the count placed"
        )
    tick = time.perf_counter()
    result = navigate(
        m,
        act,
        env,
        starts,
        goals,
        hidden,
        cfg,
        sensing=args.sensing,
        max_primitives=args.max_primitives,
        radius=args.radius,
        payload=payload,
    )
    result.update(
        seconds=round(time.perf_counter() - tick, 2),
        map=str(args.map),
        policy=source,
        sensing_m=args.sensing,
        radius_m=args.radius,
        payload=payload,
        obstacles_per_run=args.obstacles,
        obstacles_placed=placed.tolist(),
        grid=dataclasses.asdict(cfg),
        warnings=warnings,
    )
    return _write(result, args, m, env)


def _primitives(variant: str) -> tuple:
    """(env, act, its name) of a bundle directory or a library variant."""
    if Path(variant).is_dir():
        bundle = policies.load(Path(variant))
        return bundle.env, bundle.act, variant
    lib = primitives.load(variant)
    return lib.env, lib.act, f"library variant {variant}"


def _write(result: dict, args: NavigateArgs, m, env) -> dict:
    """`result` into `args.out/navigation.json`, with the plot and the video of run 0 where asked."""
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    if args.plot:
        curves.navigation(m, result["per_run"][0], out / "navigation.png")
        result["plot"] = str(out / "navigation.png")
    if args.video:
        video.navigation(m, env, result["per_run"][0], out / "navigation.gif")
        result["video"] = str(out / "navigation.gif")
    (out / "navigation.json").write_text(json.dumps(result) + "\n")
    return result
