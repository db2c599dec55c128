"""TMP-RL: the ASP task planner against Dijkstra, its bound and time limit, R-learning, the simulator."""

import math
import time
from pathlib import Path

import numpy as np
import pytest

from planners import tmp_rl

DOMAIN = Path(__file__).resolve().parents[1] / "envs" / "omni" / "maps" / "office_tmp.yaml"
TASK = ("r1", "r3", "r6")


@pytest.fixture(scope="module")
def office():
    return tmp_rl.Office(DOMAIN)


def bounded_shortest(edges, costs, task, horizon):
    """Least cost of at most `horizon` moves from the start's centre through the pickup's to the delivery's
    (dynamic programming over (location, picked) and the number of moves; independent of the ASP encoding)."""
    start, pickup, deliver = ("c", task[0]), ("c", task[1]), ("c", task[2])
    best = {(start, start == pickup): 0}
    answer = best.get((deliver, True), math.inf)
    for _ in range(horizon):
        nxt = dict(best)
        for (loc, picked), c in best.items():
            for e in edges:
                if e[0] == loc:
                    key = (e[2], picked or e[2] == pickup)
                    nxt[key] = min(nxt.get(key, math.inf), c + costs[e])
        best = nxt
        answer = min(answer, best.get((deliver, True), math.inf))
    return answer


def check_plan(office, plan, task):
    start, pickup, deliver = task
    assert plan[0][0] == ("c", start) and plan[-1][2] == ("c", deliver)
    for a, b in zip(plan[:-1], plan[1:], strict=True):
        assert a[2] == b[0]  # contiguous
    assert all(e in office.edges for e in plan)
    visits = [e[2] for e in plan]
    assert ("c", pickup) in visits and visits.index(("c", pickup)) < len(visits) - 1 or pickup == deliver


def test_asp_plans_are_optimal_and_respect_the_bound(office):
    rng = np.random.default_rng(0)
    cfg = tmp_rl.TMPConfig(solve_seconds=20.0)
    for trial in range(3):
        costs = {e: int(rng.integers(1, 60)) for e in office.edges}
        task = [TASK, ("r5", "r2", "r8"), ("r4", "r7", "r1")][trial]
        plan, optimal = tmp_rl.plan_asp(office, *task, costs, 1, None, cfg)
        assert optimal
        check_plan(office, plan, task)
        reference = bounded_shortest(office.edges, costs, task, cfg.horizon)
        assert sum(costs[e] for e in plan) == reference
        none, proven = tmp_rl.plan_asp(office, *task, costs, 1, reference, cfg)  # nothing cheaper exists
        assert none is None and proven
        worse, _ = tmp_rl.plan_asp(office, *task, costs, 1, reference + 1, cfg)
        assert sum(costs[e] for e in worse) == reference


def test_the_solver_is_time_bounded(office):
    cfg = tmp_rl.TMPConfig(solve_seconds=0.01)
    costs = {e: 1 for e in office.edges}
    tick = time.perf_counter()
    plan, optimal = tmp_rl.plan_asp(office, *TASK, costs, 1, None, cfg)
    assert time.perf_counter() - tick < 5.0  # grounding plus the bound, never a hang
    if plan is not None:
        check_plan(office, plan, TASK)


def test_the_exploration_rate_falls_by_its_decay_with_each_episode_learned(office):
    """epsilon x epsilon_decay ** (episodes learned from): with epsilon 1 a learner explores at once; with
    a decay of 0 it never explores after its first execution; the default decay (1) keeps the rate."""
    rng = np.random.default_rng(0)
    falling = tmp_rl.RLearner(office, "tmp_rl", tmp_rl.TMPConfig(epsilon=1.0, epsilon_decay=0.0))
    plan, explored = falling.plan(*TASK, rng)
    assert explored
    falling.learn(plan, [office.grid_seconds(e) for e in plan])
    assert falling.episodes == 1 and not any(falling.plan(*TASK, rng)[1] for _ in range(3))
    fixed = tmp_rl.RLearner(office, "tp_rl", tmp_rl.TMPConfig(epsilon=1.0))
    fixed.learn(plan, [office.grid_seconds(e) for e in plan])
    assert fixed.plan(*TASK, rng)[1]
    with pytest.raises(ValueError, match="epsilon_decay must be in"):
        tmp_rl.TMPConfig(epsilon_decay=1.5)


def test_r_learning_update_by_hand(office):
    learner = tmp_rl.RLearner(office, "tmp_rl", tmp_rl.TMPConfig(alpha=0.5, beta=0.25))
    e1 = office.edges[0]
    e2 = next(e for e in office.edges if e[0] == e1[2])
    learner.update(e2, -20.0)  # R(s2, a2) = 0.5 * (-20 - (-20) + 0) = 0; rho = 0.75 * -20 + 0.25 * (-20 + 0 - 0)
    assert learner.R[(e2[0], e2[1])] == pytest.approx(0.0)
    assert learner.rho[(e2[0], e2[1])] == pytest.approx(-20.0)
    learner.update(e1, -10.0)  # next state's max R = 0: R = 0.5 * (-10 + 10 + 0) = 0; rho = -10
    learner.update(e1, -30.0)  # R = 0.5*0 + 0.5*(-30 - (-10) + 0) = -10; rho = 0.75*-10 + 0.25*(-30 + 0 - 0)
    assert learner.R[(e1[0], e1[1])] == pytest.approx(-10.0)
    assert learner.rho[(e1[0], e1[1])] == pytest.approx(-15.0)


def test_simulator_means_match_the_expected_times(office):
    rng = np.random.default_rng(1)
    plan = tmp_rl.RLearner(office, "tmp", tmp_rl.TMPConfig()).greedy(*TASK)
    samples = np.array([sum(office.execute(plan, rng)) for _ in range(4000)])
    expected = sum(office.expected_seconds(e) for e in plan)
    assert abs(samples.mean() - expected) < 4 * samples.std() / math.sqrt(len(samples))
    assert office.best_expected(*TASK) <= expected


def test_tmp_repeats_its_plan_and_learners_improve_on_it(office):
    cfg = tmp_rl.TMPConfig()
    tmp = tmp_rl.experiment(office, "tmp", TASK, 6, 0, cfg)
    assert len(set(tmp["greedy_expected"])) == 1 and not any(tmp["explored"])
    learned = tmp_rl.experiment(office, "tmp_rl", TASK, 25, 0, cfg)
    assert learned["greedy_expected"][-1] < tmp["greedy_expected"][0]
    with pytest.raises(ValueError, match="method must be"):
        tmp_rl.RLearner(office, "rl", cfg)


def test_lockstep_runs_match_runs_alone_and_use_the_given_motion(office):
    """`experiments` advances runs in lockstep with the results of each run alone; a motion callback
    replaces the grid's motion times (the same times give the same costs; zero motion leaves only the
    closed doors' waits)."""
    cfg = tmp_rl.TMPConfig()
    jobs = [tmp_rl.Job("tmp_rl", TASK, 3), tmp_rl.Job("tp_rl", TASK, 4, (2, "p0"))]
    together = tmp_rl.experiments(office, jobs, 5, cfg)
    alone = [tmp_rl.experiment(office, j.method, j.task, 5, j.seed, cfg, j.door_change) for j in jobs]
    for a, b in zip(together, alone, strict=True):
        assert a["costs"] == b["costs"] and a["greedy_expected"] == b["greedy_expected"]
    calls = []

    def grid(edges):
        calls.append(len(edges))
        return [office.motion[e]["primitives"] * office.seconds_per_primitive for e in edges]

    shown = []
    same = tmp_rl.experiments(office, jobs, 5, cfg, grid, progress=lambda *a: shown.append((a, len(calls))))
    assert [r["costs"] for r in same] == [r["costs"] for r in together]
    assert len(calls) == 5 and all(n > 2 * 5 for n in calls)  # one call an episode, both runs' plans in it
    assert shown == [((k, 5), k) for k in range(1, 6)]  # progress after each episode's motion
    # the runs' learners in two worker processes: the same results, the learners brought back
    apart = tmp_rl.experiments(office, jobs, 5, cfg, grid, workers=2)
    for a, b in zip(apart, together, strict=True):
        assert a["costs"] == b["costs"] and a["greedy_expected"] == b["greedy_expected"]
        assert a["explored"] == b["explored"] and a["learner"].rho == b["learner"].rho
    assert len(calls) == 10
    still = tmp_rl.experiment(office, "tmp", TASK, 4, 0, cfg, motion=lambda edges: np.zeros(len(edges)))
    assert all(c % office.wait == 0 for c in still["costs"])


def test_runs_share_their_answers_and_a_transfer_plans_from_its_new_start(office):
    """The runs of one process share clingo's answers: a second run of the same method, task and seed
    asks nothing itself and gets what the first got. A learner continued on another task (a transfer)
    never takes an answer of its old task: its first plan leaves from the new start."""
    cfg = tmp_rl.TMPConfig()
    twins = tmp_rl.experiments(office, [tmp_rl.Job("tmp_rl", TASK, 7), tmp_rl.Job("tmp_rl", TASK, 7)], 3, cfg)
    assert twins[0]["costs"] == twins[1]["costs"] and twins[0]["learner"].rho == twins[1]["learner"].rho
    assert twins[0]["learner"].clingo_calls > 0 and twins[1]["learner"].clingo_calls == 0
    moved = ("r5", TASK[1], TASK[2])
    learner = twins[0]["learner"]
    plan = learner.greedy(*moved)
    assert plan[0][0] == ("c", "r5")
    check_plan(office, plan, moved)


def test_doors_and_rooms_leave_room_for_the_base(office):
    """Every location is a cell the 0.185 m base can stand in (its disc clear of the map, checked
    here by hand from the cells around it), and every transition has a trajectory."""
    m = office.map
    for loc in {e[0] for e in office.edges}:
        r, c = office.cell(loc)
        assert not m.occupied[r - 1 : r + 2, c - 1 : c + 2].any(), loc  # a wall within a cell closes it
    assert all(v["primitives"] >= 1 for v in office.motion.values())


@pytest.mark.slow
def test_the_benchmark_goes_on_from_its_journal_after_a_crash(tmp_path, monkeypatch):
    """`benchmarks/tmp_rl.py` with every move in the physics, killed (SIGKILL) once its first episode's
    moves are journaled: the same command replays them, drives the rest, and ends with the figures of a
    run never stopped; the JSON says how many calls were replayed and the journal is gone."""
    import json
    import os
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    script = root / "benchmarks" / "tmp_rl.py"
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, (str(root), os.environ.get("PYTHONPATH")))))
    command = [sys.executable, str(script), "--runs", "2", "--episodes", "4", "--max-primitives", "4"]
    command += ["--workers", "1", "--out", str(tmp_path)]
    whole = subprocess.run([*command, "--name", "whole"], capture_output=True, text=True, timeout=1200)
    assert whole.returncode == 0, whole.stderr[-2000:]
    journal = tmp_path / "cut.journal.jsonl"
    cut = subprocess.Popen([*command, "--name", "cut"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 1200
    while cut.poll() is None and time.time() < deadline:
        if journal.is_file() and len(journal.read_text().splitlines()) >= 2:  # the settings, one call
            break
        time.sleep(0.02)
    cut.kill()
    cut.wait()
    assert journal.is_file(), "the run was killed after its first motion call, before its end"
    kept = len(journal.read_text().splitlines()) - 1
    again = subprocess.run([*command, "--name", "cut"], capture_output=True, text=True, timeout=1200)
    assert again.returncode == 0, again.stderr[-2000:]
    assert f"continuing from {journal}: {kept} motion calls journaled" in again.stdout
    a, b = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("whole", "cut"))
    assert a["physics"]["replayed_motion_calls"] == 0 and b["physics"]["replayed_motion_calls"] == kept >= 1
    assert b["curves"] == a["curves"] and b["figures"] == a["figures"]
    assert b["physics"]["outcomes"] == a["physics"]["outcomes"] and b["physics"]["moves"] == a["physics"]["moves"]
    assert not journal.exists() and not (tmp_path / "whole.journal.jsonl").exists()
    # settings of another run: the journal is set aside, not replayed into it
    journal.write_text(json.dumps({"runs": 99}) + "\n")
    other = subprocess.run(
        [*command, "--name", "cut", "--overwrite", "--episodes", "5"], capture_output=True, text=True, timeout=1200
    )
    assert other.returncode == 0 and "set aside as" in other.stdout
    assert json.loads((tmp_path / "cut.json").read_text())["physics"]["replayed_motion_calls"] == 0
    assert (tmp_path / "cut.journal.old.jsonl").is_file()
    refused = subprocess.run([*command, "--name", "cut"], capture_output=True, text=True, timeout=120)
    assert (
        refused.returncode == 2 and "exists; pass --overwrite" in refused.stderr and "Traceback" not in refused.stderr
    )
