"""TMP-RL against TMP and TP-RL in the office domain: learning curves, transfer, a door that closes.

    python benchmarks/tmp_rl.py [--runs 50] [--episodes 40] [--jobs 2] [--out DIR] [--name tmp_rl]

Task: deliver an object from room r3 to room r6, starting in room r1 (`envs/omni/maps/office_tmp.yaml`).
Experiments (each `runs` independent runs of `episodes` episodes, seeds 0..runs-1, as the slides' 50 x 40):
  main       TMP, TP-RL and TMP-RL from scratch
  door       the same three, with door d7 (on the best route, with a detour) closed from the middle episode on
  transfer   TMP-RL continuing from the learned values of a main run, with the start moved to room
             r5, against TMP-RL from scratch on that start (the slides' change of initial state)
Per episode: the executed plan's seconds (reward = minus that) and the expected seconds of the plan
the learner would pick without exploring; the reference is the least expected time of any plan
(Dijkstra over the symbolic graph with the true probabilities).

Writes `<name>.json` (`"figures"`: tmp_rl_final_cost, tmp_final_cost, tp_rl_final_cost (mean expected
seconds of the greedy plan over the last 5 episodes), the same for the door experiment,
door_change_recovered (TMP-RL's final cost after the door closed within 5 % of the best possible),
transfer figures; per-episode mean curves) and `<name>.png` (the curves).
"""

import argparse
import multiprocessing
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(1, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = ROOT / "envs" / "omni" / "maps" / "office_tmp.yaml"
TASK = ("r1", "r3", "r6")
TRANSFER_START = "r5"
DOOR = "d7"
METHODS = ("tmp", "tp_rl", "tmp_rl")


def _job(args):
    kind, method, seed, episodes = args
    import os

    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    from planners import tmp_rl

    office = tmp_rl.Office(DOMAIN)
    cfg = tmp_rl.TMPConfig()
    if kind == "main":
        r = tmp_rl.experiment(office, method, TASK, episodes, seed, cfg)
    elif kind == "door":
        r = tmp_rl.experiment(office, method, TASK, episodes, seed, cfg, door_change=(episodes // 2, DOOR))
    else:  # transfer: learn on the main task, then move the start; or start there from scratch
        task = (TRANSFER_START, TASK[1], TASK[2])
        learner = None
        if method == "tmp_rl_transfer":
            learner = tmp_rl.experiment(office, "tmp_rl", TASK, episodes, seed, cfg)["learner"]
        r = tmp_rl.experiment(office, "tmp_rl", task, episodes // 2, seed + 10_000, cfg, learner=learner)
    learner = r.pop("learner")
    r["clingo_calls"], r["timeouts"] = learner.clingo_calls, learner.timeouts
    return kind, method, seed, r


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--name", default="tmp_rl")
    args = parser.parse_args()
    if args.runs < 1 or args.episodes < 4 or args.jobs < 1:
        parser.error("--runs and --jobs must be >= 1 and --episodes >= 4")
    from common import header, write

    from planners import tmp_rl

    office = tmp_rl.Office(DOMAIN)
    closed = dict(office.p_open, **{DOOR: 0.0})
    best = office.best_expected(*TASK)
    best_closed = office.best_expected(*TASK, closed)
    best_transfer = office.best_expected(TRANSFER_START, *TASK[1:])
    jobs = [(k, m, s, args.episodes) for k in ("main", "door") for m in METHODS for s in range(args.runs)]
    jobs += [("transfer", m, s, args.episodes) for m in ("tmp_rl_transfer", "tmp_rl_scratch") for s in range(args.runs)]
    results: dict = {}
    with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
        for n, (kind, method, _seed, r) in enumerate(pool.imap_unordered(_job, jobs), 1):
            results.setdefault(kind, {}).setdefault(method, []).append(r)
            if n % 20 == 0 or n == len(jobs):
                print(f"{n}/{len(jobs)} runs done", flush=True)
    curves, figures = {}, {}
    for kind, methods in results.items():
        for method, runs in methods.items():
            cost = np.array([r["costs"] for r in runs])
            greedy = np.array([r["greedy_expected"] for r in runs])
            curves[f"{kind}/{method}"] = {
                "executed_seconds": cost.mean(0).tolist(),
                "executed_seconds_std": cost.std(0).tolist(),
                "greedy_expected_seconds": greedy.mean(0).tolist(),
                "clingo_calls": int(sum(r["clingo_calls"] for r in runs)),
                "solver_timeouts": int(sum(r["timeouts"] for r in runs)),
            }
            figures[f"{kind}_{method}_final_cost"] = float(greedy[:, -5:].mean())
            figures[f"{kind}_{method}_final_executed"] = float(cost[:, -5:].mean())
    for m in METHODS:
        figures[f"{m}_final_cost"] = figures.pop(f"main_{m}_final_cost")
    figures["best_expected_cost"] = best
    figures["door_best_expected_cost"] = best_closed
    figures["door_change_recovered"] = bool(figures["door_tmp_rl_final_cost"] <= 1.05 * best_closed)
    figures["transfer_best_expected_cost"] = best_transfer
    figures["tmp_rl_ends_cheapest"] = bool(
        figures["tmp_rl_final_cost"] <= min(figures["tmp_final_cost"], figures["tp_rl_final_cost"])
    )
    record = header(args.name)
    record.update(
        runs=args.runs,
        episodes=args.episodes,
        task={"start": TASK[0], "pickup": TASK[1], "deliver": TASK[2]},
        door=DOOR,
        transfer_start=TRANSFER_START,
        figures=figures,
        curves=curves,
        config=tmp_rl.TMPConfig().__dict__,
        domain=str(DOMAIN.relative_to(ROOT)),
    )
    path = write(args.name, record, args.out)
    plot(curves, figures, path.with_suffix(".png"), args)
    for k, v in figures.items():
        print(f"{k:>32}: {v:.1f}" if isinstance(v, float) else f"{k:>32}: {v}")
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
            (line,) = ax.plot(x, c["greedy_expected_seconds"], label=f"{m.replace('_', '-').upper()} (greedy plan)")
            ax.plot(x, c["executed_seconds"], ":", color=line.get_color(), alpha=0.6, label="  executed")
        ax.axhline(best, color="k", lw=0.8, ls="--", label="best possible")
        ax.set_xlabel("episode")
        ax.set_ylabel("execution time (s)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"TMP-RL in the office domain: mean over {args.runs} runs", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
