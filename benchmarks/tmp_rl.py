"""TMP-RL against TMP and TP-RL in the office domain: learning curves, transfer, a door that closes.

    python benchmarks/tmp_rl.py [--runs 50] [--episodes 40] [--motion physics|grid] [--variant no_payload]
                                [--workers CORES] [--out DIR] [--name tmp_rl]

Task: deliver an object from room r3 to room r6, starting in room r1 (`envs/omni/maps/office_tmp.yaml`).
Experiments (each `runs` independent runs of `episodes` episodes, seeds 0..runs-1, as the slides' 50 x 40):
  main       TMP, TP-RL and TMP-RL from scratch
  door       the same three, with passage p0 between the corridors (on the best route; the detour costs
             about 100 s) closed from the middle episode on
  transfer   TMP-RL continuing from the learned values of a main run, with the start moved to room
             r5, against TMP-RL from scratch on that start (the slides' change of initial state)
Execution (`--motion`): `physics` drives every transition of every run's plan with the hierarchical
navigation in MJX (`mjxrl.navigation.cell_mover`: value iteration over the learned primitives of
`--variant`, the base's footprint checked against the map), all runs in lockstep and each episode's
transitions in one batch, from the transition's start cell offset by U(-noise, noise); a move's time
is the primitives it drove x 10 s, and a failed move (collision, stuck, out of primitives) costs
`--failure-s` more (both times a crowd's factor). `grid` is the grid-level simulator: the
value-iteration trajectory's primitives x 10 s, no failures. Crowds and doors as the domain file says, in both.
Per episode: the executed plan's seconds (reward = minus that) and the expected seconds of the plan
the learner would pick without exploring; the reference is the least expected time of any plan
(Dijkstra over the symbolic graph with the true probabilities).

Writes `<name>.json` (`"figures"`: tmp_rl_final_cost, tmp_final_cost, tp_rl_final_cost (mean expected
seconds of the greedy plan over the last 5 episodes), the same for the door experiment,
door_change_recovered (TMP-RL's final cost after the door closed within 5 % of the best possible),
transfer figures, the 95 % interval over runs of each final figure (`*_ci95`, half-widths), and
TMP-RL's final executed time against the best possible and against the other two's intervals;
per-episode mean and standard deviation curves) and `<name>.png` (the curves, a band over runs).

Nothing is lost on a crash: with `--motion physics` every episode's moves (their seconds and outcomes)
are journaled in `<name>.journal.jsonl` beside the JSON as they are driven, and the same command again
replays them (the learners plan again, seconds an episode) and drives only the moves not yet driven.
The journal is removed once the JSON is written; one of other settings is set aside as `.old.jsonl`.
"""

import copy
import json
import os
import time
from collections import Counter
from pathlib import Path

from mjxrl import runtime  # noqa: E402

# on a CPU, one host device a core: the moves' lanes split over them (1.5x on two cores)
runtime.split_cpu(os.cpu_count() or 1)
runtime.configure()  # before any JAX computation (the office's grid planner is one)

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = ROOT / "envs" / "omni" / "maps" / "office_tmp.yaml"
TASK = ("r1", "r3", "r6")
TRANSFER_START = "r5"
DOOR = "p0"
METHODS = ("tmp", "tp_rl", "tmp_rl")


def physics_motion(office, args, tally: Counter, runs: int):
    """Each transition driven by the hierarchical navigation in MJX (`mjxrl.navigation.cell_mover`), all
    of an episode's transitions in one batch: its seconds are the primitives it drove x their 10 s,
    plus `failure_s` when it failed (a collision, stuck, or out of primitives: the robot is put at
    the destination by hand); a crowd's factor scales the whole (`Office.execute`)."""
    from mjxrl import navigation, primitives
    from planners import grid_vi

    lib = primitives.load(args.variant)
    batch = runs * 16  # `runs` in lockstep; a delivery is about 14 transitions, so one call holds an episode
    mover = navigation.cell_mover(
        office.map, lib.env, lib.act, grid_vi.GridConfig(), batch, args.max_primitives, office.radius, args.noise
    )
    def motion(edges, call: int):
        """`call`: this motion's how-manyth call (from 0), its draws' seed: a replayed call skips none."""
        tick = time.perf_counter()
        rng = np.random.default_rng([12345, call])
        count, outcome = mover([office.cell(e[0]) for e in edges], [office.cell(e[2]) for e in edges], rng)
        tally["motion_seconds"] += time.perf_counter() - tick
        tally.update(outcome.tolist())
        grid = np.array([office.motion[e]["primitives"] for e in edges])
        tally.update({"more_primitives_than_grid": int((count > grid).sum()), "fewer": int((count < grid).sum())})
        return count * office.seconds_per_primitive + np.where(outcome == "success", 0.0, args.failure_s)

    return motion


class Journal:
    """The physics' answers of a run, one JSON line a motion call (its edges, seconds and tally) after
    a line of the run's settings, appended and synced as each call ends. A journal of the same
    settings is replayed: call k returns its journaled answer while its edges are call k's of this
    run (the runs are deterministic given their seeds), and from the first call that differs on
    everything is driven again."""

    def __init__(self, path: Path, settings: dict):
        self.path, self.settings, self.entries, self.calls, self.replayed = path, settings, [], 0, 0
        if path.is_file():
            lines = path.read_text().splitlines()
            head, entries = (json.loads(lines[0]) if lines else None), []
            for line in lines[1:]:
                try:
                    entries.append(json.loads(line))
                except ValueError:  # a line cut short by the crash: the calls before it count
                    break
            if head == settings:
                self.entries = entries
                print(f"continuing from {path}: {len(entries)} motion calls journaled", flush=True)
            else:
                aside = path.with_suffix(".old.jsonl")
                path.replace(aside)
                print(f"{path} holds a run of other settings: set aside as {aside}", flush=True)
        self._rewrite()

    def _rewrite(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        tmp.write_text("".join(json.dumps(x) + "\n" for x in (self.settings, *self.entries)))
        tmp.replace(self.path)

    def wrap(self, motion, tally: Counter):
        """`motion(edges, call)` answered from the journal where it can, journaling what it drives;
        `call` counts this wrapped motion's calls (the journal's count less those before the wrap)."""
        first = self.calls

        def journaled(edges):
            k, key = self.calls, [[str(x) for x in e] for e in edges]
            self.calls += 1
            if k < len(self.entries):
                entry = self.entries[k]
                if entry["edges"] == key:
                    tally.update(entry["tally"])
                    self.replayed += 1
                    return np.asarray(entry["seconds"], float)
                print(f"motion call {k + 1} differs from the journal's: driven again from it on", flush=True)
                self.entries = self.entries[:k]
                self._rewrite()
            before = dict(tally)
            seconds = np.asarray(motion(edges, k - first), float)
            delta = {n: v - before.get(n, 0) for n, v in tally.items() if v != before.get(n, 0)}
            self.entries.append({"edges": key, "seconds": seconds.tolist(), "tally": delta})
            with self.path.open("a") as f:
                f.write(json.dumps(self.entries[-1]) + "\n")
                f.flush()
                os.fsync(f.fileno())
            return seconds

        return journaled


def shown(what: str, since: float):
    """A progress line after each episode of an experiment's runs: episodes done, seconds, time left."""

    def line(done: int, episodes: int) -> None:
        spent = time.perf_counter() - since
        left = spent / done * (episodes - done)
        print(f"  {what}: episode {done}/{episodes}, {spent:.0f} s, about {left:.0f} s left", flush=True)

    return line


def main() -> None:
    from common import arguments, header, writable, write

    parser = arguments(__doc__, "tmp_rl")
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--motion", choices=("physics", "grid"), default="physics")
    parser.add_argument("--variant", default="no_payload", help="primitive library (physics motion)")
    parser.add_argument("--noise", type=float, default=0.02, help="start offset of each move, m and rad")
    parser.add_argument("--failure-s", type=float, default=300.0, help="seconds a failed move costs on top")
    parser.add_argument("--max-primitives", type=int, default=24, help="primitives a move may take")
    parser.add_argument(
        "--epsilon-decay", type=float, default=1.0, help="the exploration rate's factor an episode (1: fixed)"
    )
    parser.add_argument(
        "--workers", type=int, default=os.cpu_count() or 1, help="processes the runs' task planners share (the cores)"
    )
    args = parser.parse_args()
    if args.runs < 1 or args.episodes < 4 or args.max_primitives < 1 or args.failure_s < 0 or args.noise < 0:
        parser.error("--runs and --max-primitives must be >= 1, --episodes >= 4, --failure-s and --noise >= 0")
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if not 0 <= args.epsilon_decay <= 1:
        parser.error(f"--epsilon-decay must be in [0, 1], got {args.epsilon_decay}")
    path = writable(args.name, args.out, args.overwrite)  # refused now, not after the run
    from planners import tmp_rl

    physics = args.motion == "physics"
    settings = {k: v for k, v in vars(args).items() if k not in ("out", "name", "overwrite", "workers")}
    journal = Journal(path.with_suffix(".journal.jsonl"), settings) if physics else None
    office = tmp_rl.Office(DOMAIN)
    cfg = tmp_rl.TMPConfig(epsilon_decay=args.epsilon_decay)
    closed = dict(office.p_open, **{DOOR: 0.0})
    best = office.best_expected(*TASK)
    best_closed = office.best_expected(*TASK, closed)
    best_transfer = office.best_expected(TRANSFER_START, *TASK[1:])
    tally: Counter = Counter()
    tick = time.perf_counter()
    # every run of an experiment in lockstep: main and door first, then the transfer, which continues
    # the main experiment's TMP-RL learners with the start moved (against TMP-RL from scratch there)
    first = [(k, m, s) for k in ("main", "door") for m in METHODS for s in range(args.runs)]
    jobs = [tmp_rl.Job(m, TASK, s, (args.episodes // 2, DOOR) if k == "door" else None) for k, m, s in first]
    motion = journal.wrap(physics_motion(office, args, tally, len(jobs)), tally) if physics else None
    done = tmp_rl.experiments(office, jobs, args.episodes, cfg, motion, args.workers, shown("main and door", tick))
    print(
        f"main and door: {len(jobs)} runs x {args.episodes} episodes in {time.perf_counter() - tick:.0f} s", flush=True
    )
    results: dict = {}
    for (kind, method, _), r in zip(first, done, strict=True):
        results.setdefault(kind, {}).setdefault(method, []).append(r)
    moved = (TRANSFER_START, TASK[1], TASK[2])
    learned = [copy.deepcopy(r["learner"]) for r in results["main"]["tmp_rl"]]
    second = [tmp_rl.Job("tmp_rl", moved, s + 10_000, None, learned[s]) for s in range(args.runs)]
    second += [tmp_rl.Job("tmp_rl", moved, s + 10_000) for s in range(args.runs)]
    motion = journal.wrap(physics_motion(office, args, tally, len(second)), tally) if physics else None
    done = tmp_rl.experiments(
        office, second, args.episodes // 2, cfg, motion, args.workers, shown("transfer", time.perf_counter())
    )
    for i, r in enumerate(done):
        results.setdefault("transfer", {}).setdefault(
            "tmp_rl_transfer" if i < args.runs else "tmp_rl_scratch", []
        ).append(r)
    seconds = time.perf_counter() - tick
    planning = sum(
        sum(r["planning_seconds"]) for methods in results.values() for runs in methods.values() for r in runs
    )
    print(f"all runs in {seconds:.0f} s ({planning:.0f} s of it planning)", flush=True)
    curves, figures = {}, {}
    for kind, methods in results.items():
        for method, runs in methods.items():
            cost = np.array([r["costs"] for r in runs])
            greedy = np.array([r["greedy_expected"] for r in runs])
            curves[f"{kind}/{method}"] = {
                "executed_seconds": cost.mean(0).tolist(),
                "executed_seconds_std": cost.std(0).tolist(),
                "greedy_expected_seconds": greedy.mean(0).tolist(),
                "greedy_expected_seconds_std": greedy.std(0).tolist(),
                "clingo_calls": int(sum(r["learner"].clingo_calls for r in runs)),
                "solver_timeouts": int(sum(r["learner"].timeouts for r in runs)),
            }
            figures[f"{kind}_{method}_final_cost"] = float(greedy[:, -5:].mean())
            figures[f"{kind}_{method}_final_executed"] = float(cost[:, -5:].mean())
            # the 95 % interval of the mean over runs of each run's last five episodes
            for name, per_run in (("cost", greedy[:, -5:].mean(1)), ("executed", cost[:, -5:].mean(1))):
                half = 1.96 * per_run.std(ddof=1) / np.sqrt(len(per_run)) if len(per_run) > 1 else float("nan")
                figures[f"{kind}_{method}_final_{name}_ci95"] = float(half)
    for m in METHODS:
        figures[f"{m}_final_cost"] = figures.pop(f"main_{m}_final_cost")
    figures["best_expected_cost"] = best
    figures["door_best_expected_cost"] = best_closed
    figures["door_change_recovered"] = bool(figures["door_tmp_rl_final_cost"] <= 1.05 * best_closed)
    figures["transfer_best_expected_cost"] = best_transfer
    figures["tmp_rl_ends_cheapest"] = bool(
        figures["tmp_rl_final_cost"] <= min(figures["tmp_final_cost"], figures["tp_rl_final_cost"])
    )
    # the slides' claim as the issue states it: TMP-RL's final executed time within 2 % of the least
    # possible, and its 95 % interval below TMP's and TP-RL's
    ours = figures["main_tmp_rl_final_executed"], figures["main_tmp_rl_final_executed_ci95"]
    figures["tmp_rl_executed_over_best"] = ours[0] / best
    figures["tmp_rl_executed_within_2pct"] = bool(ours[0] <= 1.02 * best)
    figures["tmp_rl_executed_below_others_ci95"] = bool(
        all(
            ours[0] + ours[1] < figures[f"main_{m}_final_executed"] - figures[f"main_{m}_final_executed_ci95"]
            for m in ("tmp", "tp_rl")
        )
    )
    from mjxrl.navigation import OUTCOMES

    moves = sum(tally[k] for k in OUTCOMES)
    record = header(args.name)
    record.update(
        runs=args.runs,
        episodes=args.episodes,
        motion=args.motion,
        physics=None
        if not physics
        else {
            "variant": args.variant,
            "start_noise": args.noise,
            "failure_s": args.failure_s,
            "max_primitives": args.max_primitives,
            "moves": moves,
            "outcomes": {k: tally[k] for k in OUTCOMES},
            "move_success_rate": tally["success"] / max(1, moves),
            # moves whose primitives differ from their grid trajectory's (the grid simulator's time)
            "moves_longer_than_grid": tally["more_primitives_than_grid"],
            "moves_shorter_than_grid": tally["fewer"],
            "seconds": round(tally["motion_seconds"], 1),  # in the physics, compilation included
            # episodes' moves a crashed run had driven, replayed from its journal (0: one process ran it all)
            "replayed_motion_calls": journal.replayed,
        },
        seconds=round(seconds, 1),  # this process' wall time
        planning_seconds=round(planning, 1),  # the learners choosing their plans (clingo calls), summed over runs
        workers=args.workers,  # processes the planning was spread over
        task={"start": TASK[0], "pickup": TASK[1], "deliver": TASK[2]},
        door=DOOR,
        transfer_start=TRANSFER_START,
        figures=figures,
        curves=curves,
        config=cfg.__dict__,
        domain=str(DOMAIN.relative_to(ROOT)),
    )
    path = write(args.name, record, args.out, args.overwrite)
    if journal is not None:
        journal.path.unlink()  # the JSON holds the run now
    plot(curves, figures, path.with_suffix(".png"), args)
    for k, v in figures.items():
        print(f"{k:>32}: {v:.1f}" if isinstance(v, float) else f"{k:>32}: {v}")
    if physics:
        p = record["physics"]
        print(
            f"moves in the physics: {moves}, outcomes {p['outcomes']}, longer / shorter than their grid "
            f"trajectory: {p['moves_longer_than_grid']} / {p['moves_shorter_than_grid']}"
        )
    print(f"wrote {path} and {path.with_suffix('.png')}")


def plot(curves, figures, path, args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    panels = [
        ("main", METHODS, figures["best_expected_cost"], "from scratch"),
        ("door", METHODS, figures["door_best_expected_cost"], f"door {DOOR} closes at episode {args.episodes // 2}"),
        (
            "transfer",
            ("tmp_rl_transfer", "tmp_rl_scratch"),
            figures["transfer_best_expected_cost"],
            f"start moved to {TRANSFER_START}",
        ),
    ]
    for ax, (kind, methods, best, title) in zip(axes, panels, strict=True):
        for m in methods:
            c = curves.get(f"{kind}/{m}")
            if not c:
                continue
            x = np.arange(1, len(c["greedy_expected_seconds"]) + 1)
            mean = np.asarray(c["greedy_expected_seconds"])
            (line,) = ax.plot(x, mean, label=f"{m.replace('_', '-').upper()} (greedy plan)")
            if "greedy_expected_seconds_std" in c:  # the spread over runs: mean +- one standard deviation
                std = np.asarray(c["greedy_expected_seconds_std"])
                ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.15, lw=0)
            ax.plot(x, c["executed_seconds"], ":", color=line.get_color(), alpha=0.6, label="  executed")
        ax.axhline(best, color="k", lw=0.8, ls="--", label="best possible")
        ax.set_xlabel("episode")
        ax.set_ylabel("execution time (s)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(
        f"TMP-RL in the office domain: mean (band: one standard deviation) over {args.runs} runs, "
        f"moves in the {args.motion}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
