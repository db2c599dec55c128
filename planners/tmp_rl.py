"""TMP-RL: task-motion planning that learns from execution (Jiang, Yang, Zhang, Stone, IROS 2019).

A service robot in an office (`envs/omni/maps/office_tmp.yaml`: rooms, corridors and doors on a grid
map) delivers an object: from its start room to the pickup room, then to the delivery room.

- Task planner: answer set programming with clingo. The encoding (`ENCODING`) derives the robot's
  locations (a room's centre, a door's side in a room) and its actions (approach a door of the room
  it is in, go through a door, enter the room's centre) from `room/1` and `joins/2` facts, and asks
  for a plan of at most `horizon` steps that visits the pickup room's centre and then the delivery
  room's. Action costs are facts; `#minimize` sums them, and with a quality bound the plan must cost
  less than the current best (quality = sum of rho over the plan, cost = -quality). Each call is
  time-bounded (`solve_seconds`): when it runs out, the best model found so far is returned.
- Motion costs: each navigation action is refined by the grid value-iteration planner
  (`grid_vi`): its trajectory on the map, in movement primitives, gives the action's cost.
- R-learning: update (1) of the slides on every executed transition, with learning rates alpha and
  beta; `R(s, a)` and the gain `rho(s, a)` (indexed by state and action, as the plan quality sums it).
- Execution (`Office.execute`): each transition's motion time, either measured in the physics (the
  hierarchical navigation in MJX, `mjxrl.navigation.cell_mover`, passed in as `motion`) or from the
  grid (the value-iteration trajectory's primitives x `seconds_per_primitive`, 10 s each); crossing a
  crowded corridor multiplies it by a factor drawn from U(1, crowd), and a closed door (open with its
  probability on each attempt) costs `closed_wait_s` before it is opened. Reward = -execution time.
  The base is a disc (`radius`): rooms, door sides and trajectories are those it can stand in.
  `experiments` runs many runs in lockstep, an episode of each at a time, so that one batched call
  moves every run's plan.

Three planners share the loop (Algorithm 2 of the slides, with Algorithm 1 inside):
  tmp     task-motion planning: costs from the motion planner only, never updated (no exploration)
  tp_rl   task planning with RL: costs from rho alone, optimistic (0) where unknown, epsilon exploration
  tmp_rl  both: actions never executed are priced by the motion planner (Algorithm 1), executed ones
          by rho learned from execution (Algorithm 2), epsilon exploration
Exploration plans with random action costs.
"""

import dataclasses
import math
import time
from pathlib import Path

import clingo
import jax.numpy as jnp
import numpy as np
import yaml

from planners import grid_vi, maps
from robots.omni import BASE_RADIUS

ENCODING = """
side(D,R) :- joins(D,R).
loc(c(R)) :- room(R).
loc(s(D,R)) :- side(D,R).
in(c(R),R) :- room(R).
in(s(D,R),R) :- side(D,R).
edge(L,approach(D),s(D,R)) :- in(L,R), side(D,R), L != s(D,R).
edge(s(D,R),through(D),s(D,R2)) :- side(D,R), side(D,R2), R != R2.
edge(L,enter(R),c(R)) :- in(L,R), L != c(R).
price(L,A,M,C) :- edge(L,A,M), cost(L,A,M,C).
price(L,A,M,C) :- edge(L,A,M), not priced(L,A,M), default_cost(C).
priced(L,A,M) :- cost(L,A,M,_).

at(L,0) :- start(L).
{ do(L,A,M,T) : edge(L,A,M) } 1 :- step(T).
:- do(L,A,M,T), not at(L,T).
moved(T) :- do(_,_,_,T).
at(M,T+1) :- do(_,_,M,T).
at(L,T+1) :- at(L,T), step(T), not moved(T).
:- moved(T), step(T), T > 0, not moved(T-1).
picked(T) :- at(c(P),T), pickup(P).
picked(T+1) :- picked(T), step(T).
:- not picked(N), horizon(N).
:- not at(c(B),N), deliver(B), horizon(N).
:- do(L,A,M,T), picked(T), at(c(B),T), deliver(B).
% what the horizon leaves: L reachable from the start by step T; from L the delivery within K steps
% (near/2), the pickup and then the delivery within K steps (via/2); moves outside them are never in a
% plan, and ruling them out before the search makes each call about a fifth faster
reach(L,0) :- start(L).
reach(L,T+1) :- reach(L,T), step(T).
reach(M,T+1) :- reach(L,T), edge(L,_,M), step(T).
near(c(B),0) :- deliver(B).
near(L,K+1) :- near(L,K), K < N, horizon(N).
near(L,K+1) :- edge(L,_,M), near(M,K), K < N, horizon(N).
via(c(P),K) :- pickup(P), near(c(P),K).
via(L,K+1) :- via(L,K), K < N, horizon(N).
via(L,K+1) :- edge(L,_,M), via(M,K), K < N, horizon(N).
:- do(L,_,_,T), not reach(L,T).
:- do(_,_,M,T), horizon(N), not near(M,N-T-1).
:- at(L,T), step(T), not picked(T), horizon(N), not via(L,N-T).
:- bound(B), #sum { C,L,A,M,T : do(L,A,M,T), price(L,A,M,C) } >= B.
#minimize { C,L,A,M,T : do(L,A,M,T), price(L,A,M,C) }.
#show do/4.
"""


@dataclasses.dataclass(frozen=True)
class TMPConfig:
    alpha: float = 0.2  # R's learning rate
    beta: float = 0.2  # rho's learning rate
    epsilon: float = 0.1  # probability of an exploring plan (tp_rl, tmp_rl)
    epsilon_decay: float = 1.0  # ... times this at each episode the learner has learned from (1: the slides')
    horizon: int = 16  # task-plan steps at most
    solve_seconds: float = 2.0  # each clingo call's time bound
    inner_iterations: int = 10  # Algorithm 1: plans asked for, each better than the last, at most

    def __post_init__(self):
        if not (0 <= self.epsilon <= 1 and 0 <= self.epsilon_decay <= 1):
            raise ValueError(
                f"epsilon and epsilon_decay must be in [0, 1], got {self.epsilon} and {self.epsilon_decay}"
            )


def _symbol(loc) -> str:
    kind, *rest = loc
    return f"c({rest[0]})" if kind == "c" else f"s({rest[0]},{rest[1]})"


class Office:
    """The office domain: its map, rooms, doors, crowds, the symbolic graph and its motion costs."""

    def __init__(self, path: str | Path, radius: float = BASE_RADIUS):
        path = Path(path)
        spec = yaml.safe_load(path.read_text())
        self.spec, self.path, self.radius = spec, path, radius
        self.map = maps.load(path.parent / spec["map"])
        # what the base can stand in (its disc clear of the map), as navigation plans it
        self.blocked = maps.inflate(self.map, self.map.occupied, radius)
        self.rooms = {k: tuple(v) for k, v in spec["rooms"].items()}
        self.doors = spec["doors"]
        self.crowds = spec.get("crowds", {})
        self.wait = float(spec["closed_wait_s"])
        self.seconds_per_primitive = float(spec["seconds_per_primitive"])
        self.p_open = {d: float(v["p_open"]) for d, v in self.doors.items()}
        self.edges = self._edges()
        self.motion = self._motion_costs()

    def side_cell(self, door: str, room: str) -> tuple[int, int]:
        """The nearest cell free for the base on `room`'s side of the door's middle cell, along the
        door's normal (a door in a horizontal wall opens up and down)."""
        cells = [tuple(c) for c in self.doors[door]["cells"]]
        r, c = cells[len(cells) // 2]
        target = self.rooms[room]
        h, w = self.map.occupied.shape
        if len(cells) > 1:
            horizontal = len({row for row, _ in cells}) == 1
        else:  # a one-cell door: in a horizontal wall when walls lie left and right of it
            horizontal = all(0 <= cc < w and self.map.occupied[r, cc] for cc in (c - 1, c + 1))
        normal = (int(np.sign(target[0] - r)), 0) if horizontal else (0, int(np.sign(target[1] - c)))
        for k in (1, 2, 3):
            o = (r + k * normal[0], c + k * normal[1])
            if normal != (0, 0) and 0 <= o[0] < h and 0 <= o[1] < w and not self.blocked[o]:
                return o
        raise ValueError(f"door {door} of {self.path} leaves no room for the base ({self.radius} m) on {room}'s side")

    def cell(self, loc) -> tuple[int, int]:
        return self.rooms[loc[1]] if loc[0] == "c" else self.side_cell(loc[1], loc[2])

    def room_of(self, loc) -> str:
        return loc[1] if loc[0] == "c" else loc[2]

    def _edges(self) -> list[tuple]:
        """The symbolic transitions (loc, action, loc'), by the same rules as the ASP encoding."""
        sides = [(d, r) for d, v in self.doors.items() for r in v["rooms"]]
        locs = [("c", r) for r in self.rooms] + [("s", d, r) for d, r in sides]
        edges = []
        for loc in locs:
            room = self.room_of(loc)
            for d, r in sides:
                if r == room and loc != ("s", d, r):
                    edges.append((loc, ("approach", d), ("s", d, r)))
            if loc != ("c", room):
                edges.append((loc, ("enter", room), ("c", room)))
        for d, v in self.doors.items():
            a, b = v["rooms"]
            edges += [(("s", d, a), ("through", d), ("s", d, b)), (("s", d, b), ("through", d), ("s", d, a))]
        return edges

    def _motion_costs(self) -> dict:
        """Primitives of each edge's trajectory (grid value iteration on the map the base can stand in, doors
        open, batched over goal cells)."""
        goals = sorted({self.cell(e[2]) for e in self.edges})
        for room, cell in self.rooms.items():
            if self.blocked[cell]:
                raise ValueError(f"room {room}'s cell {cell} in {self.path} is too near a wall for the base")
        occ = np.repeat(self.blocked[None], len(goals), 0)
        cfg = grid_vi.GridConfig()
        sol = grid_vi.solve_batch(jnp.asarray(occ), jnp.asarray(goals, jnp.int32), cfg)
        policy = {g: np.asarray(sol.policy[i]) for i, g in enumerate(goals)}
        out = {}
        for loc, action, nxt in self.edges:
            path, moves, reached = grid_vi.extract_path(policy[self.cell(nxt)], self.cell(loc), self.cell(nxt), cfg)
            if not reached:
                raise ValueError(f"the office map has no path for {loc} -> {nxt}")
            out[(loc, action, nxt)] = {"primitives": len(moves), "path": path}
        return out

    def grid_seconds(self, edge) -> float:
        """The motion time of `edge` on the grid: its trajectory's primitives x `seconds_per_primitive`."""
        return self.motion[edge]["primitives"] * self.seconds_per_primitive

    def execute(
        self, plan: list[tuple], rng: np.random.Generator, p_open: dict | None = None, motion=None
    ) -> list[float]:
        """Seconds each transition of `plan` took: its motion's seconds (`motion`, one per transition,
        e.g. measured in the physics; by default the grid trajectory's primitives x
        `seconds_per_primitive`), times a crowd factor, plus the wait at a closed door."""
        p_open = p_open or self.p_open
        out = []
        for i, (loc, action, nxt) in enumerate(plan):
            seconds = self.grid_seconds((loc, action, nxt)) if motion is None else float(motion[i])
            room = self.room_of(loc)
            if action[0] != "through" and room in self.crowds:
                seconds *= rng.uniform(1.0, self.crowds[room])
            if action[0] == "through" and rng.random() > p_open[action[1]]:
                seconds += self.wait
            out.append(seconds)
        return out

    def expected_seconds(self, edge, p_open: dict | None = None) -> float:
        p_open = p_open or self.p_open
        loc, action, _ = edge
        seconds = self.grid_seconds(edge)
        if action[0] != "through" and self.room_of(loc) in self.crowds:
            seconds *= (1.0 + self.crowds[self.room_of(loc)]) / 2.0
        if action[0] == "through":
            seconds += (1.0 - p_open[action[1]]) * self.wait
        return seconds

    def best_expected(self, start: str, pickup: str, deliver: str, p_open: dict | None = None) -> float:
        """The least expected execution time of a delivery (Dijkstra on the symbolic graph, twice)."""
        import heapq

        def dijkstra(source, target):
            dist, heap = {source: 0.0}, [(0.0, source)]
            while heap:
                d, u = heapq.heappop(heap)
                if u == target:
                    return d
                if d > dist.get(u, math.inf):
                    continue
                for e in self.edges:
                    if e[0] == u:
                        nd = d + self.expected_seconds(e, p_open)
                        if nd < dist.get(e[2], math.inf):
                            dist[e[2]] = nd
                            heapq.heappush(heap, (nd, e[2]))
            return math.inf

        return dijkstra(("c", start), ("c", pickup)) + dijkstra(("c", pickup), ("c", deliver))


def _parse(symbol: clingo.Symbol) -> tuple:
    def loc(s):
        return ("c", s.arguments[0].name) if s.name == "c" else ("s", s.arguments[0].name, s.arguments[1].name)

    lsym, asym, msym, tsym = symbol.arguments
    return tsym.number, (loc(lsym), (asym.name, asym.arguments[0].name), loc(msym))


def plan_asp(
    office: Office, start: str, pickup: str, deliver: str, costs: dict, default: int, bound: int | None, cfg: TMPConfig
) -> tuple[list[tuple] | None, bool]:
    """A task plan of cost < `bound` (integer costs per edge; `default` for edges without one) or None.

    Returns (plan, optimal): the best model clingo found within `solve_seconds`, and whether it proved it optimal.
    """
    facts = [f"room({r})." for r in office.rooms]
    facts += [f"joins({d},{r})." for d, v in office.doors.items() for r in v["rooms"]]
    facts += [
        f"start(c({start})).",
        f"pickup({pickup}).",
        f"deliver({deliver}).",
        f"horizon({cfg.horizon}).",
        f"step(0..{cfg.horizon - 1}).",
        f"default_cost({default}).",
    ]
    facts += [f"cost({_symbol(e[0])},{e[1][0]}({e[1][1]}),{_symbol(e[2])},{int(c)})." for e, c in costs.items()]
    if bound is not None:
        facts.append(f"bound({int(bound)}).")
    ctl = clingo.Control(["--opt-mode=opt", "--opt-strategy=bb,hier", "--warn=none"])
    ctl.add("base", [], ENCODING + "\n".join(facts))
    ctl.ground([("base", [])])
    best = []

    def on_model(model):
        best[:] = [sorted(_parse(s) for s in model.symbols(shown=True))]

    with ctl.solve(on_model=on_model, async_=True) as handle:
        finished = handle.wait(cfg.solve_seconds)
        if not finished:
            handle.cancel()
        result = handle.get()
    if not best:
        return None, bool(finished and result.unsatisfiable)
    return [edge for _, edge in best[0]], bool(finished)


class RLearner:
    """R(s, a) and rho(s, a) tables, and what each method plans with."""

    def __init__(self, office: Office, method: str, cfg: TMPConfig):
        if method not in ("tmp", "tp_rl", "tmp_rl"):
            raise ValueError(f"method must be tmp, tp_rl or tmp_rl, got {method!r}")
        self.office, self.method, self.cfg = office, method, cfg
        self.R: dict = {}
        self.rho: dict = {}
        self.executed: set = set()
        self.clingo_calls = 0
        self.timeouts = 0
        self.episodes = 0  # executions learned from (the exploration rate falls with them by epsilon_decay)
        self.cache: dict = {}  # (task, costs, default, bound) -> (plan, optimal); `_Runs` shares one among its runs

    def __getstate__(self) -> dict:  # a learner travels between processes without its (shared) answer cache
        return {**self.__dict__, "cache": {}}

    def _max_r(self, loc) -> float:
        values = [v for (s, _), v in self.R.items() if s == loc]
        return max(values) if values else 0.0

    def update(self, edge, reward: float) -> None:
        """Update (1): R(s,a) <- (1-a) R + a (r - rho(s,a) + max R(s',.)),
        rho(s,a) <- (1-b) rho + b (r + max R(s',.) - max R(s,.))."""
        s, a, s2 = edge
        key = (s, a)
        r_old, rho_old = self.R.get(key, 0.0), self.rho.get(key, reward)
        nxt, cur = self._max_r(s2), self._max_r(s)
        self.R[key] = (1 - self.cfg.alpha) * r_old + self.cfg.alpha * (reward - rho_old + nxt)
        self.rho[key] = (1 - self.cfg.beta) * rho_old + self.cfg.beta * (reward + nxt - cur)

    def motion_reward(self, edge) -> float:
        return -self.office.grid_seconds(edge)

    def costs(self) -> tuple[dict, int]:
        """Integer costs (deciseconds) per edge for the planner, and the default for edges without one."""
        if self.method == "tmp":
            return {e: round(-10 * self.motion_reward(e)) for e in self.office.edges}, 0
        known = {e: max(0, round(-10 * self.rho[(e[0], e[1])])) for e in self.office.edges if (e[0], e[1]) in self.rho}
        return known, 0

    def plan(self, start, pickup, deliver, rng) -> tuple[list[tuple], bool]:
        """(plan, explored): with probability epsilon an exploring plan, else the greedy one."""
        epsilon = self.cfg.epsilon * self.cfg.epsilon_decay**self.episodes
        if self.method != "tmp" and rng.random() < epsilon:  # exploring: random action costs
            costs = {e: int(rng.integers(1, 1000)) for e in self.office.edges}
            self.clingo_calls += 1
            plan, _ = plan_asp(self.office, start, pickup, deliver, costs, 1, None, self.cfg)
            return plan, True
        return self.greedy(start, pickup, deliver), False

    def greedy(self, start, pickup, deliver) -> list[tuple]:
        """Algorithm 1 (inner loop): ask for better plans until none exists (or the iterations run out)."""
        office = self.office
        best, bound = None, None
        for _ in range(self.cfg.inner_iterations):
            costs, default = self.costs()
            key = ((start, pickup, deliver), tuple(sorted(costs.items())), default, bound)
            if key in self.cache:  # a question asked before, by this run or another: the same answer
                plan, optimal = self.cache[key]  # (clingo is deterministic)
            else:
                self.clingo_calls += 1
                plan, optimal = plan_asp(office, start, pickup, deliver, costs, default, bound, self.cfg)
                self.cache[key] = (plan, optimal)
                if not optimal:
                    self.timeouts += 1
            if plan is None:
                break
            refined = False
            if self.method == "tmp_rl":
                # Algorithm 1, lines 12-15: navigation actions never executed are refined by the motion
                # planner, their reward the trajectory's; those executed keep what execution taught
                for e in plan:
                    if (e[0], e[1]) not in self.rho:
                        self.update(e, self.motion_reward(e))
                        refined = True
                costs, default = self.costs()
            cost = sum(costs.get(e, default) for e in plan)
            if best is None or cost < bound:
                best, bound = plan, cost
            if optimal and not refined:  # proven optimal under unchanged costs: nothing better exists
                break
        return best

    def learn(self, plan, seconds) -> None:
        """Algorithm 2 (outer loop): execution rewards update R and rho."""
        if self.method == "tmp":
            return
        self.episodes += 1
        for edge, s in zip(plan, seconds, strict=True):
            self.update(edge, -s)
            self.executed.add((edge[0], edge[1]))


@dataclasses.dataclass
class Job:
    """One run: a method on a task from a seed; `door_change` = (episode, door) closes that door from
    then on; `learner` continues a learner (a transfer), else a new one."""

    method: str
    task: tuple
    seed: int
    door_change: tuple | None = None
    learner: "RLearner | None" = None


class _Runs:
    """Runs of `experiments` and what each keeps between episodes (its rng, learner, doors, record):
    `plan` asks every run for its episode's plan, `finish` executes the plans with the motion times
    given, learns, and records. In the calling process or in a worker process (`_serve`)."""

    def __init__(self, office: Office, cfg: TMPConfig, jobs: list[Job]):
        self.office = office
        self.runs = [
            {
                "job": job,
                "rng": np.random.default_rng(job.seed),
                "learner": job.learner or RLearner(office, job.method, cfg),
                "p_open": dict(office.p_open),
                "out": {"costs": [], "greedy_expected": [], "explored": [], "planning_seconds": []},
            }
            for job in jobs
        ]
        shared: dict = {}  # one answer cache for these runs: many ask the same questions (same costs)
        for r in self.runs:
            r["learner"].office = office
            r["learner"].cache = shared

    def plan(self, ep: int) -> list[list[tuple]]:
        plans = []
        for r in self.runs:
            job, out = r["job"], r["out"]
            if job.door_change and ep == job.door_change[0]:
                r["p_open"][job.door_change[1]] = 0.0
            tick = time.perf_counter()
            plan, explore = r["learner"].plan(*job.task, r["rng"])
            out["planning_seconds"].append(time.perf_counter() - tick)
            out["explored"].append(explore)
            plans.append(plan)
        return plans

    def finish(self, plans: list[list[tuple]], moved: list | None) -> None:
        for i, (r, plan) in enumerate(zip(self.runs, plans, strict=True)):
            job, out, learner = r["job"], r["out"], r["learner"]
            seconds = self.office.execute(plan, r["rng"], r["p_open"], None if moved is None else moved[i])
            learner.learn(plan, seconds)
            out["costs"].append(float(sum(seconds)))
            greedy = learner.greedy(*job.task)
            out["greedy_expected"].append(float(sum(self.office.expected_seconds(e, r["p_open"]) for e in greedy)))

    def results(self) -> list[dict]:
        return [{**r["out"], "learner": r["learner"]} for r in self.runs]

    def close(self) -> None:
        pass


def _serve(conn, office: Office, cfg: TMPConfig, jobs: list[Job]) -> None:
    """A worker process: its share of the runs, driven by the messages of `experiments`."""
    runs = _Runs(office, cfg, jobs)
    while True:
        what, arg = conn.recv()
        if what == "plan":
            conn.send(runs.plan(arg))
        elif what == "finish":
            runs.finish(*arg)
            conn.send(None)
        else:
            conn.send(runs.results())
            return


class _Workers:
    """The runs split over `count` worker processes (run i in worker i mod count), asked in parallel."""

    def __init__(self, office: Office, cfg: TMPConfig, jobs: list[Job], count: int):
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")  # never fork a process that has started JAX
        self.share = [list(range(k, len(jobs), count)) for k in range(count)]
        self.conns, self.procs = [], []
        for idx in self.share:
            here, there = ctx.Pipe()
            proc = ctx.Process(target=_serve, args=(there, office, cfg, [jobs[i] for i in idx]), daemon=True)
            proc.start()
            self.conns.append(here)
            self.procs.append(proc)
        self.n = len(jobs)

    def _ask(self, messages) -> list:
        for conn, message in zip(self.conns, messages, strict=True):
            conn.send(message)
        return [conn.recv() for conn in self.conns]

    def _merge(self, parts) -> list:
        out = [None] * self.n
        for idx, part in zip(self.share, parts, strict=True):
            for i, v in zip(idx, part, strict=True):
                out[i] = v
        return out

    def plan(self, ep: int) -> list:
        return self._merge(self._ask([("plan", ep)] * len(self.conns)))

    def finish(self, plans: list, moved: list | None) -> None:
        pick = lambda seq, idx: None if seq is None else [seq[i] for i in idx]  # noqa: E731
        self._ask([("finish", (pick(plans, idx), pick(moved, idx))) for idx in self.share])

    def results(self) -> list:
        out = self._merge(self._ask([("results", None)] * len(self.conns)))
        for proc in self.procs:
            proc.join(timeout=30)
        return out

    def close(self) -> None:
        for proc in self.procs:
            if proc.is_alive():
                proc.kill()


def experiments(
    office: Office, jobs: list[Job], episodes: int, cfg: TMPConfig, motion=None, workers: int = 1, progress=None
) -> list[dict]:
    """The runs of `jobs` in lockstep, one episode of every run at a time, so that one call executes
    every run's plan. `motion(edges) -> seconds [len(edges)]` gives each transition's motion time
    (e.g. the hierarchical navigation in the physics, batched over the edges); None: the grid's.
    `workers` > 1: the runs' learners and task planners live in that many processes, which plan (and
    learn) in parallel; the results are the same for any count (each run keeps its own rng).

    Per run and episode: `costs` (the executed plan's seconds) and `greedy_expected` (the expected
    seconds, under the true door and crowd probabilities and the grid's motion times, of the plan the
    learner would choose without exploring). `progress(episode, episodes)` is called after each episode
    of every run."""
    workers = max(1, min(int(workers), len(jobs)))
    runs = _Runs(office, cfg, jobs) if workers == 1 else _Workers(office, cfg, jobs, workers)
    try:
        for ep in range(episodes):
            plans = runs.plan(ep)
            moved = None
            if motion is not None:  # one call for every run's plan, cut back into the runs' parts
                seconds = np.asarray(motion([e for plan in plans for e in plan]), float)
                moved = np.split(seconds, np.cumsum([len(plan) for plan in plans])[:-1])
            runs.finish(plans, moved)
            if progress is not None:
                progress(ep + 1, episodes)
        return runs.results()
    finally:
        runs.close()


def experiment(
    office: Office,
    method: str,
    task: tuple,
    episodes: int,
    seed: int,
    cfg: TMPConfig,
    door_change: tuple | None = None,
    learner: RLearner | None = None,
    motion=None,
) -> dict:
    """One run of `episodes` deliveries (`experiments` of one job): its costs, greedy_expected,
    explored, planning_seconds, and its learner."""
    return experiments(office, [Job(method, task, seed, door_change, learner)], episodes, cfg, motion)[0]
