"""Batched planners: IK goal sets, collision-free paths (dense re-check), PRM against SciPy's Dijkstra."""

import collections
import dataclasses
import importlib
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.sparse import csgraph

from mjxrl import plan
from mjxrl.planning import reach_env
from planners.sampling import PlannerConfig, batches, dense_path_free, env_problems, solve
from robots import collision, panda

# small enough for the CPU; the poles scene makes some problems need a way round
CFG = PlannerConfig(
    nodes=256,
    roadmap_nodes=96,
    radius=3.0,
    neighbours=6,
    max_iters=300,
    shortcut_tries=16,
    path_capacity=64,
    goals=4,
    ik_seeds=16,
    ik_iters=48,
)
N = 6
prm_module = importlib.import_module("planners.sampling.prm")  # the module, not the function of that name
core = importlib.import_module("planners.sampling.core")


@pytest.fixture(scope="module")
def problems():
    env = reach_env("panda_poles")
    keys = jax.random.split(jax.random.PRNGKey(3), N)
    return env_problems(env, keys, jax.random.split(jax.random.PRNGKey(4), N), CFG)


@pytest.fixture(scope="module")
def results(problems):
    keys = jax.random.split(jax.random.PRNGKey(5), N)
    return {name: solve(name, problems, keys, CFG) for name in ("rrt", "rrtc", "prm", "lazyprm")}


def test_goal_set_reaches_the_target_within_d(problems):
    ok = np.asarray(problems.goal_ok)
    assert ok.any(1).all()
    g = jax.vmap(jax.vmap(lambda q: panda.gripper_pose(q).pos))(problems.goals)
    err = np.linalg.norm(np.asarray(g) - np.asarray(problems.target)[:, None], axis=-1)
    assert np.all(err[ok] <= CFG.distance_threshold)
    goals = np.asarray(problems.goals)[ok]
    assert np.all(goals >= panda.Q_MIN - 1e-6) and np.all(goals <= panda.Q_MAX + 1e-6)
    free = jax.vmap(jax.vmap(lambda q, o: ~collision.in_collision(q, o), (0, None)))(problems.goals, problems.obstacles)
    assert np.all(np.asarray(free)[ok])


@pytest.mark.parametrize("name", ["rrt", "rrtc", "prm", "lazyprm"])
def test_paths_are_free_and_join_start_to_goal_region(name, problems, results):
    r = results[name]
    success = np.asarray(r.success)
    assert success.mean() >= 0.5, f"{name} solved {success.sum()} of {N}"
    longest = int(np.max(np.asarray(r.length)))  # the padding repeats the last waypoint: no need to check it
    free = jax.jit(jax.vmap(dense_path_free))(r.path[:, : max(longest, 2)], r.length, problems.obstacles)
    assert np.all(np.asarray(free)[success])
    for i in np.flatnonzero(success):
        n = int(r.length[i])
        path = np.asarray(r.path[i, :n])
        np.testing.assert_allclose(path[0], np.asarray(problems.start[i]), atol=1e-6)
        end = np.asarray(panda.gripper_pose(jnp.asarray(path[-1])).pos)
        assert np.linalg.norm(end - np.asarray(problems.target[i])) <= CFG.distance_threshold
        np.testing.assert_allclose(float(r.jd[i]), np.linalg.norm(np.diff(path, axis=0), axis=1).sum(), rtol=1e-5)


def test_prm_shortest_path_matches_scipy(problems):
    """Our Dijkstra on the checked roadmap against SciPy's on the same graph."""
    cfg = CFG
    key = jax.random.PRNGKey(11)
    for i in range(3):
        p = jax.tree.map(lambda x, i=i: x[i], problems)
        verts, ok, nbr, cand, lengths = prm_module.roadmap(p, key, cfg)

        def check(args, p=p):
            a, ends = args
            return jax.vmap(lambda b: prm_module.edge_free(a, b, p.obstacles, cfg, cfg.radius_samples))(ends)

        edge_ok = cand & jax.lax.map(check, (verts, verts[nbr]))
        w = prm_module._weights(verts.shape[0], nbr, edge_ok, lengths)
        dist, parent, goal = prm_module.dijkstra(w, 0, prm_module._is_goal(p, ok))
        dense = np.asarray(w, np.float64)
        ref = csgraph.dijkstra(np.where(np.isfinite(dense), dense, 0.0), directed=False, indices=0)
        goals = np.flatnonzero(np.asarray(prm_module._is_goal(p, ok)))
        best = ref[goals].min()
        if not np.isfinite(best):
            assert int(goal) < 0
            continue
        assert int(goal) in goals
        np.testing.assert_allclose(float(dist[goal]), best, rtol=1e-5)
        # the parent chain walks back to the start and adds up to the distance
        node, total = int(goal), 0.0
        while node != 0:
            total += dense[node, int(parent[node])]
            node = int(parent[node])
        np.testing.assert_allclose(total, best, rtol=1e-5)


def test_lazy_prm_finds_the_eager_prm_path():
    """On the same roadmap (same key), Lazy PRM's shortest valid path has PRM's length."""
    env = reach_env("panda_cuboid")
    cfg = PlannerConfig(**{**CFG.__dict__, "shortcut_tries": 0, "max_iters": 64 * 40})
    keys = jax.random.split(jax.random.PRNGKey(8), 4)
    problems = env_problems(env, keys, jax.random.split(jax.random.PRNGKey(9), 4), cfg)
    eager = solve("prm", problems, keys, cfg)
    lazy = solve("lazyprm", problems, keys, cfg)
    np.testing.assert_array_equal(np.asarray(eager.success), np.asarray(lazy.success))
    s = np.asarray(eager.success)
    np.testing.assert_allclose(np.asarray(eager.jd)[s], np.asarray(lazy.jd)[s], rtol=1e-5)


def test_plan_cli(tmp_path, capsys, results):
    """The CLI on the fixture's settings and shapes (so its compiled planners are reused)."""
    out = tmp_path / "plan.json"
    settings = [f"planner.{k}={v}" for k, v in CFG.__dict__.items()]
    assert plan.main(["panda", "planner=rrtc", "env=panda_poles", f"n={N}", f"out={out}", *settings]) == 0
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert last["planners"]["rrtc"]["problems"] == N
    saved = json.loads(out.read_text())
    assert len(saved["problems"]) == N and len(saved["results"]["rrtc"]["paths"]) == N
    # the written problems are solved again from the file: the same starts, targets and obstacles
    assert plan.main(["panda", "planner=rrt", f"problems={out}", f"out={tmp_path / 'again.json'}", *settings]) == 0
    again = json.loads((tmp_path / "again.json").read_text())
    for a, b in zip(saved["problems"], again["problems"], strict=True):
        np.testing.assert_allclose(a["start"], b["start"], atol=1e-6)
        np.testing.assert_allclose(a["boxes"], b["boxes"], atol=1e-6)
    capsys.readouterr()
    for bad in (
        ["arm"],
        ["panda", "planner=astar"],
        ["panda", "planner.nodes=x"],
        ["panda", "planner.step=-1"],
        ["panda", "env=brax"],
        ["panda", "problems=/nonexistent.json"],
        ["panda", "speed=3"],
    ):
        assert plan.main(bad) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: ") and len(err.splitlines()) == 1, err


def test_batches_fitted_to_a_memory_budget_give_the_one_call_results(problems, optimized):
    """A budget under the whole batch's memory (XLA's analysis) splits it into equal calls; every
    problem's result is the one-call result. (Both compiled at XLA's full optimisation, as the commands
    compile them: at the suite's lowest level a lane's rounding depends on the batch's size, and one
    problem of six took another branch of RRT-Connect.)"""
    keys = jax.random.split(jax.random.PRNGKey(5), N)
    wide = dataclasses.replace(CFG, layout="wide")  # the layout whose memory grows with the batch
    whole = batches.fit("rrtc", problems, keys, wide, budget=2**40)
    assert whole.size == N and whole.bytes > 0
    seen = []
    out, fitted, seconds = batches.solve_batches(
        "rrtc", problems, keys, wide, budget=int(whole.bytes / 2.5), progress=lambda d, t: seen.append((d, t))
    )
    assert fitted.size == 2 and fitted.bytes <= whole.bytes / 2.5 and seconds > 0
    assert seen == [(0, N), (2, N), (4, N), (6, N)]
    one = solve("rrtc", problems, keys, wide)
    np.testing.assert_array_equal(out.success, np.asarray(one.success))
    np.testing.assert_allclose(out.jd, np.asarray(one.jd), rtol=1e-5)
    np.testing.assert_allclose(out.path, np.asarray(one.path), atol=1e-5)


@pytest.mark.parametrize("name", ["rrtc"])
def test_the_loop_layout_answers_as_the_wide_one_a_thread_a_core(name, problems, optimized, monkeypatch):
    """A CPU's layout (problems one after another, edges checked a block at a time up to a hit, the
    calls over one thread a core) returns the wide layout's answers; progress moves call by call. (PRM
    and Lazy PRM run in the loop layout in the `results` fixture here, checked against the dense
    re-check and SciPy's Dijkstra.)"""
    keys = jax.random.split(jax.random.PRNGKey(5), N)
    wide = solve(name, problems, keys, dataclasses.replace(CFG, layout="wide"))
    monkeypatch.setattr(batches, "cores", lambda: 2)
    seen = []
    out, fitted, _ = batches.solve_batches(
        name, problems, keys, dataclasses.replace(CFG, layout="loop"), 2**40, progress=lambda d, t: seen.append(d)
    )
    assert fitted.size == 1 and seen == list(range(N + 1))  # 6 problems, 2 threads, 8 calls a thread at most
    np.testing.assert_array_equal(out.success, np.asarray(wide.success))
    np.testing.assert_allclose(out.jd, np.asarray(wide.jd), rtol=1e-5)
    np.testing.assert_allclose(out.path, np.asarray(wide.path), atol=1e-5)


def test_an_edge_check_block_by_block_agrees_with_the_whole_edge_at_once(problems):
    """Edges of 0 to 0.7 rad (past the 26 configurations a 0.5 rad step may check: refused) among the
    poles: the loop layout's blocks give the wide check's answer, edge by edge."""
    obstacles = jax.tree.map(lambda x: x[0], problems.obstacles)
    k0, k1, k2 = jax.random.split(jax.random.PRNGKey(11), 3)
    q0 = jax.random.uniform(k0, (256, 7), minval=panda.Q_MIN, maxval=panda.Q_MAX)
    way = jax.random.normal(k1, (256, 7))
    q1 = q0 + way / jnp.linalg.norm(way, axis=-1, keepdims=True) * jax.random.uniform(k2, (256, 1), maxval=0.7)
    check = lambda cfg: jax.jit(jax.vmap(lambda a, b: core.edge_free(a, b, obstacles, cfg, cfg.step_samples)))  # noqa: E731
    wide = np.asarray(check(dataclasses.replace(CFG, layout="wide"))(q0, q1))
    loop = np.asarray(check(dataclasses.replace(CFG, layout="loop"))(q0, q1))
    np.testing.assert_array_equal(loop, wide)
    length = np.linalg.norm(np.asarray(q1 - q0), axis=-1)
    assert not wide[length > 0.5 + CFG.resolution].any()  # too long for the step's samples: refused
    assert 0.2 < wide.mean() < 0.9, wide.mean()  # both kinds of answer are there to agree on


def test_the_reach_fields_named_reward_only_leave_every_configuration_alone():
    """The fields `PandaReach.reward_only` names (the plans of cells apart only in these are shared)
    change no problem, start or observation of an episode; max_speed, not named, moves the starts."""
    from envs.panda.reach import PandaReach, ReachConfig

    env = PandaReach(ReachConfig())
    other = {"reward": "cartes", "boost": 3.0, "step_penalty": 0.5, "collision_reward": -1000.0, "shaping": 10.0}
    other |= {"clearance_cost": 2.0, "clearance_margin": 0.2}
    assert set(other) == set(env.reward_only) <= set(env.traceable)
    keys = jax.random.split(jax.random.PRNGKey(3), 8)

    @jax.jit
    def episodes(values):
        e = env.with_values(values)
        problems = jax.vmap(e.sample_problem)(keys)
        state = jax.vmap(e.reset_to)(problems, keys)
        return problems, state.pipeline_state.qpos, state.obs

    def values(**changed):
        fields = {f: changed.get(f, getattr(env.config, f)) for f in env.traceable}
        return {f: jax.tree.map(jnp.asarray, env.encode(f, v)) for f, v in fields.items()}

    base = jax.device_get(episodes(values()))
    for field, value in other.items():
        again = jax.device_get(episodes(values(**{field: value})))
        for a, b in zip(jax.tree.leaves(base), jax.tree.leaves(again), strict=True):
            np.testing.assert_array_equal(a, b, err_msg=field)
    faster = jax.device_get(episodes(values(max_speed=1.0)))
    assert not np.allclose(base[1], faster[1])  # the start walk is max_speed's


def test_kept_plans_are_found_by_what_their_problems_are_made_from(tmp_path, monkeypatch):
    """The smoothness comparison keeps the planners' paths under the env's settings (less the
    reward's) and the configurations' keys, not the problems' bits: problems a few ulps apart (as
    another process on a GPU computes them) read the kept paths back; another speed, other keys,
    another planner, or starts and targets made otherwise solve again."""
    import types

    from envs.panda.evaluation import configuration_keys
    from envs.panda.reach import PandaReach, ReachConfig
    from mjxrl import smoothness

    keys, starts = configuration_keys(0, 4, 2)
    same = smoothness._identity(PandaReach(ReachConfig(reward="const")), (keys, starts))
    assert same == smoothness._identity(PandaReach(ReachConfig(reward="cartes", shaping=10.0)), (keys, starts))
    faster = smoothness._identity(PandaReach(ReachConfig(max_speed=1.0)), (keys, starts))
    other = smoothness._identity(PandaReach(ReachConfig()), configuration_keys(1, 4, 2))
    assert len({same, faster, other}) == 3
    calls, solved_starts = [], []
    posed = collections.namedtuple("Posed", "start target goals")  # the fields a kept set is checked against

    def solve(name, problems, k, cfg, budget, most=None, progress=None):
        calls.append(name)
        solved_starts.append(np.asarray(problems.start))
        # a problem's paths are its own: here its length is a function of its start alone
        jd = np.asarray(problems.start).sum(axis=1) + {"rrt": 0.0, "prm": 100.0}[name]
        n = k.shape[0]
        result = types.SimpleNamespace(jd=jd, cd=np.ones(n), success=np.ones(n, bool))
        return result, None, 0.0

    monkeypatch.setattr(smoothness.batches, "solve_batches", solve)
    rng = np.random.default_rng(0)
    problems = posed(
        start=rng.uniform(-1, 1, (4, 7)).astype(np.float32),
        target=rng.uniform(-1, 1, (4, 3)).astype(np.float32),
        goals=rng.uniform(-1, 1, (4, 3, 7)).astype(np.float32),
    )
    one_ulp = posed(*(np.nextafter(v, np.float32(2)) for v in problems))
    cfg = PlannerConfig()
    first = smoothness._solved("rrt", problems, keys, same, cfg, tmp_path, 1 << 30, None)
    again = smoothness._solved("rrt", one_ulp, keys, same, cfg, tmp_path, 1 << 30, None)
    assert calls == ["rrt"] and np.array_equal(first["jd"], again["jd"])
    smoothness._solved("rrt", problems, keys, faster, cfg, tmp_path, 1 << 30, None)
    smoothness._solved("prm", problems, keys, same, cfg, tmp_path, 1 << 30, None)
    assert calls == ["rrt", "rrt", "prm"]
    # the same keys and settings but problems made otherwise (the code changed): solved again
    moved = problems._replace(target=problems.target + np.float32(0.01))
    smoothness._solved("rrt", moved, keys, same, cfg, tmp_path, 1 << 30, None)
    assert calls == ["rrt", "rrt", "prm", "rrt"] and len(solved_starts[-1]) == 4
    # one problem of the set made otherwise (a draw that came out another way on another card):
    # that one alone is solved again, the others' kept paths stay, each in its place
    start = problems.start.copy()
    start[2] += np.float32(0.5)
    one_moved = moved._replace(start=start)
    out = smoothness._solved("rrt", one_moved, keys, same, cfg, tmp_path, 1 << 30, None)
    assert calls[-1] == "rrt" and len(calls) == 5
    np.testing.assert_array_equal(solved_starts[-1], start[2:3])
    np.testing.assert_allclose(out["jd"], start.sum(axis=1), rtol=1e-6)
    kept = smoothness._solved("rrt", one_moved, keys, same, cfg, tmp_path, 1 << 30, None)  # now all kept
    assert len(calls) == 5 and np.array_equal(kept["jd"], out["jd"])
