"""Hierarchical navigation: value iteration picks primitives, the physics executes them, obstacles appear.

The primitive controller here is the drive-kinematics one (`primitives.kinematic`, not the learned
policies, which need the GPU run): the test is of the navigation loop around it, with the base's
footprint (a 0.185 m disc) checked against the map.
"""

import os
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from mjxrl import curves, navigate, navigation, primitives, video
from planners import grid_vi, maps
from robots import omni

ROOT = Path(__file__).resolve().parents[1]


def clearance(m, occupied, x, y):
    """Distance (m) from (x, y) to the nearest occupied cell's square, cell by cell (independent of maps)."""
    best = np.inf
    for r, c in np.argwhere(occupied):
        x0, y1 = maps.cell_center(m, (r, c))
        dx = max(abs(x - x0) - m.cell / 2, 0.0)
        dy = max(abs(y - y1) - m.cell / 2, 0.0)
        best = min(best, np.hypot(dx, dy))
    return best


@pytest.fixture(scope="module")
def result():
    m = maps.load(ROOT / "envs" / "omni" / "maps" / "lab.txt")
    cfg = grid_vi.GridConfig()
    lib = primitives.kinematic()
    starts, goals = np.array([[0, 17], [8, 17], [0, 0]]), np.array([[8, 0], [0, 2], [8, 16]])
    plan_map = maps.inflate(m, m.occupied, omni.BASE_RADIUS)
    first = grid_vi.solve_batch(jnp.asarray(np.repeat(plan_map[None], 3, 0)), jnp.asarray(goals), cfg)
    rng = np.random.default_rng(0)
    hidden = np.stack(
        [navigation.place_obstacles(m, np.asarray(first.policy[i]), starts[i], goals[i], 2, rng, cfg) for i in range(3)]
    )
    return (
        m,
        lib.env,
        hidden,
        navigation.navigate(m, lib.act, lib.env, starts, goals, hidden, cfg, sensing=1.5, max_primitives=40),
    )


def test_runs_reach_their_goals_around_obstacles_they_meet(result):
    m, _, hidden, res = result
    assert res["success_rate"] == 1.0 and res["replans_per_run"] >= 1.0
    for i, run in enumerate(res["per_run"]):
        assert run["cells"][0] == run["start"] and run["cells"][-1] == run["goal"]
        assert hidden[i].sum() == 2 and run["replans"] >= 1
        truth = m.occupied | hidden[i]
        for x, y, _ in run["poses"][::5]:  # the base's disc never touched an occupied cell
            assert clearance(m, truth, x, y) > omni.BASE_RADIUS
        # each primitive moved the base one or four cells, as its name says
        for (r0, c0), (r1, c1), name in zip(run["cells"][:-1], run["cells"][1:], run["primitives"], strict=True):
            assert abs(r1 - r0) + abs(c1 - c0) == (4 if name.endswith("_1m") else 1)
        assert run["time_to_goal_s"] == len(run["primitives"]) * 10.0
        assert run["final_error_m"] < 0.05


def test_lockstep_runs_drive_as_each_run_alone(result):
    """Runs that end at different primitives: once some have ended, only the live ones drive (in pieces
    of powers of two); each run's record is the one it gets navigating alone."""
    m, env, hidden, res = result
    lengths = [len(r["primitives"]) for r in res["per_run"]]
    assert len(set(lengths)) > 1  # they do end apart, so the batch shrinks
    cfg, act = grid_vi.GridConfig(), primitives.kinematic().act
    for i, run in enumerate(res["per_run"]):
        alone = navigation.navigate(
            m,
            act,
            env,
            np.array([run["start"]]),
            np.array([run["goal"]]),
            hidden[i : i + 1],
            cfg,
            sensing=1.5,
            max_primitives=40,
        )["per_run"][0]
        assert alone["primitives"] == run["primitives"] and alone["outcome"] == run["outcome"]
        np.testing.assert_allclose(alone["poses"], run["poses"], atol=1e-5)


def test_plot_and_video(result, tmp_path):
    m, env, _, res = result
    curves.navigation(m, res["per_run"][0], tmp_path / "nav.png")
    assert (tmp_path / "nav.png").stat().st_size > 10_000
    if os.environ.get("MUJOCO_GL") != "egl":
        pytest.skip("rendering needs MUJOCO_GL=egl")
    video.navigation(m, env, res["per_run"][0], tmp_path / "nav.gif")
    assert (tmp_path / "nav.gif").stat().st_size > 10_000


@pytest.mark.parametrize(
    "args, message",
    [
        (["start=0,0"], "map=FILE is required"),
        (["map=envs/omni/maps/lab.txt", "n=0"], "must be >= 1"),
        (["map=envs/omni/maps/lab.txt", "plot=yes"], "true or false"),
        (["map=envs/omni/maps/lab.txt", "variant=nonesuch"], "no primitive policies"),
        (["map=envs/omni/maps/lab.txt", "start=2,4", "variant=nonesuch"], "no primitive policies"),
        (["map=envs/omni/maps/lab.txt", "speed=3"], "unknown key 'speed'"),
        (["map=envs/omni/maps/lab.txt", "radius=-0.1"], "radius must be >= 0"),
        (["map=envs/omni/maps/lab.txt", "payload=heavy"], "payload must be MASS or MASS,X,Y"),
        (["map=envs/omni/maps/lab.txt", "payload=40,0.2,0"], "lifts a wheel"),
        (["map=envs/omni/maps/lab.txt", "variant=kinematic", "start=1,3"], "within the base's radius (0.185 m)"),
    ],
)
def test_bad_input_is_one_line_with_status_2(args, message, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert navigate.main(args) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err


def test_a_payload_outside_the_policys_training_is_named_in_a_warning():
    from envs.omni.primitive import OmniPrimitive, PrimitiveConfig

    cond = OmniPrimitive(PrimitiveConfig(payload_max=5.0))
    assert navigation.payload_warning(cond, (2.5, 0.1, 0.05)) is None
    assert "outside the policy's trained range (0-5 kg within 0.12 m" in navigation.payload_warning(cond, (6.0, 0, 0))
    assert navigation.payload_warning(cond, (1.0, 0.15, 0.0)) is not None  # beyond the trained reach
    fixed = OmniPrimitive(PrimitiveConfig(payload_mass=4.0, payload_x=0.1, payload_y=0.05))
    assert navigation.payload_warning(fixed, (4.0, 0.1, 0.05)) is None
    assert "trained with 4 kg at (0.1, 0.05) m" in navigation.payload_warning(fixed, (0.0, 0.0, 0.0))
    bare = OmniPrimitive(PrimitiveConfig())
    assert navigation.payload_warning(bare, (0.0, 0.3, 0.0)) is None  # no mass: where is moot
    assert "trained with no payload; the base carries 2 kg" in navigation.payload_warning(bare, (2.0, 0.0, 0.0))


def test_more_obstacles_than_fit_are_a_warning_and_the_json_says_how_many(tmp_path, capsys):
    """`obstacles=500` on the lab map: fewer fit where the goal stays reachable; the command says so in
    one warning line and `navigation.json` records the count asked for and the count placed."""
    import json

    argv = [f"map={ROOT / 'envs' / 'omni' / 'maps' / 'lab.txt'}", "variant=kinematic", "n=1", "obstacles=500"]
    argv += ["start=0,17", "goal=8,0", f"out={tmp_path}"]
    assert navigate.main(argv) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "obstacles=500 but only" in warnings[0], warnings
    record = json.loads((tmp_path / "navigation.json").read_text())
    placed = record["obstacles_placed"]
    assert record["obstacles_per_run"] == 500 and len(placed) == 1 and 0 < placed[0] < 500


@pytest.mark.slow
def test_the_readmes_navigate_examples_run_without_a_warning(tmp_path, capsys, monkeypatch):
    """Every `python -m mjxrl.navigate` line of the README, as written (its output in tmp_path): exit 0,
    and no warning (the lab example used to warn on every run that some runs had fewer obstacles)."""
    import re

    readme = (ROOT / "README.md").read_text()
    found = set(re.findall(r"python -m mjxrl\.navigate (map=[^\n`|]*)", readme))
    examples = sorted(e for e in found if (ROOT / e.split()[0].removeprefix("map=")).is_file())  # not map=FILE
    assert len(examples) >= 3, examples
    monkeypatch.chdir(ROOT)
    for i, words in enumerate(examples):
        capsys.readouterr()
        assert navigate.main([*words.split(), f"out={tmp_path / str(i)}"]) == 0, words
        err = capsys.readouterr().err
        assert "warning" not in err.lower(), (words, err)


@pytest.mark.parametrize("batch", [1, 3, 20, 256, 480, 4800])
def test_the_live_runs_drive_in_pieces_that_cover_each_once(batch):
    """Every count of live runs of a batch: pieces in order, each lane in one piece, sizes powers of two
    (16 at least) or the whole batch, no more lanes than the smallest power of two at or above the count."""
    for count in range(1, batch + 1):
        pieces = navigation._pieces(count, batch)
        assert [at for at, _ in pieces] == list(np.cumsum([0] + [s for _, s in pieces[:-1]]))
        total = sum(size for _, size in pieces)
        assert count <= total <= max(count, min(batch, max(16, 1 << (count - 1).bit_length())))
        for _, size in pieces:
            assert size == batch or (size >= 16 and size & (size - 1) == 0)


def test_the_cell_mover_drives_each_move_as_a_navigation_of_its_own():
    """`cell_mover` keeps each goal's plan between calls (the map never changes); its moves are those of
    `navigate` given the same starts, goals and start offsets, planning every map itself, and a second
    call of the same moves, from the goals it solved before, drives the same primitives again."""
    m = maps.load(ROOT / "envs" / "omni" / "maps" / "lab.txt")
    cfg, lib, noise = grid_vi.GridConfig(), primitives.kinematic(), 0.02
    starts, goals = np.array([[0, 17], [8, 17], [0, 0], [4, 9]]), np.array([[8, 0], [0, 2], [8, 16], [8, 0]])
    move = navigation.cell_mover(m, lib.env, lib.act, cfg, batch=4, max_primitives=30, noise=noise)
    count, outcome = move(starts, goals, np.random.default_rng(7))
    offsets = np.random.default_rng(7).uniform(-1.0, 1.0, (4, 3)) * noise
    alone = navigation.navigate(
        m, lib.act, lib.env, starts, goals, np.zeros((4, *m.occupied.shape), bool), cfg,
        sensing=0.0, max_primitives=30, start_offsets=offsets,
    )  # fmt: skip
    assert count.tolist() == [len(r["primitives"]) for r in alone["per_run"]]
    assert outcome.tolist() == [r["outcome"] for r in alone["per_run"]] == ["success"] * 4
    again, _ = move(starts[::-1], goals[::-1], np.random.default_rng(7))  # every goal's plan kept from before
    assert sorted(again.tolist()) == sorted(count.tolist()) and min(count) >= 2


def test_a_map_the_base_cannot_cross_is_one_line_with_status_2(tmp_path, capsys):
    """A goal behind a wall, and a map where no two cells the base can stand in connect: one line each,
    before any physics runs."""
    walled = tmp_path / "walled.txt"
    walled.write_text("\n".join(["." * 6 + "#" + "." * 6] * 7) + "\n")  # a wall through the whole map
    tight = tmp_path / "tight.txt"
    tight.write_text("\n".join(["#####", "#...#", "#####"]) + "\n")  # no cell two cells from a wall
    for words, message in (
        ([f"map={walled}", "start=3,2", "goal=3,10", "variant=kinematic"], "cannot be reached from start"),
        ([f"map={tight}", "variant=kinematic"], "no start and goal cells connected"),
    ):
        assert navigate.main(words) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
