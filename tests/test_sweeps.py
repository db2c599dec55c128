"""Sweeps as one program (`mjxrl.program`, `mjxrl.driver`, `mjxrl.reproduce`): cells that differ in seed and
traceable env keys share one compiled program and each ends as it ends run alone; everything else splits the groups;
bad input in any cell fails before anything runs."""

import csv
import json
import shutil

import jax
import pytest
import yaml

from envs.panda.reach import PandaReach
from mjxrl import config, program, reproduction, train
from tests.conftest import TINY_PANDA

VOLATILE = {"wall_time", "steps_per_second"}


def _rows(run_dir):
    with (run_dir / "metrics.csv").open() as f:
        return [{k: v for k, v in r.items() if k not in VOLATILE} for r in csv.DictReader(f)]


def test_plan_groups_by_everything_but_seed_and_traceable_keys(tmp_path):
    def cfg(*overrides):
        return config.load(["env=panda", "algo=sac", *overrides, f"run_dir={tmp_path}"])

    cfgs = [
        cfg("seed=0"),
        cfg("seed=1", "env.collision_reward=-1000"),
        cfg("env.reward=orient", "env.max_speed=1.0"),
        cfg("algo=td3"),  # another algorithm
        cfg("env.max_steps=20"),  # another horizon: traced, the episode bound padded
        cfg("env=panda_cuboid"),  # another scene env: the scene traced, its obstacle rows padded
        cfg("env.clearance_obs=true"),  # the clearance slot: padded, switched on in this lane
        cfg("seeds=2"),  # a multi-seed run trains alone
        cfg("seed=7", "env.boost=5"),
        cfg("env.target_tries=64"),  # a shape no program pads
    ]
    groups = program.plan(cfgs)
    assert groups == [[0, 1, 2, 4, 5, 6, 8], [3], [7], [9]]
    padded = PandaReach.padded([cfgs[i].env for i in groups[0]])
    pads = {(c.pad_boxes, c.pad_spheres, c.pad_capsules, c.pad_variables, c.pad_steps, c.pad_clearance) for c in padded}
    assert pads == {(1, 0, 0, 0, 100, True)}  # the cuboid's box, panda_cuboid's 100 steps, one clearance slot
    assert [c.scene for c in padded] == ["none"] * 4 + ["cuboid", "none", "none"]  # the lanes keep their values
    assert PandaReach.padded([cfgs[0].env, cfgs[1].env]) == [cfgs[0].env, cfgs[1].env]  # same shapes: untouched


def test_a_bad_key_in_any_cell_fails_before_anything_runs(tmp_path, capsys):
    root = tmp_path / "sweep"
    argv = ["-m", "env=panda,panda_nope", "algo=sac", f"run_dir={root}"]
    assert train.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "panda_nope" in err[0], err
    assert not root.exists()


TABLE = """
name: tiny
paper: safety
envs: [panda]
algos: [sac]
seeds: [0]
rows:
  ours: []
  other: [env.max_speed=0.3, env.reward=cartes]
planners: [rrt]
scales:
  smoke:
    train: [{train}]
    protocol: {{n_configs: 2, repeats: 2, safety_configs: 2, batch: 8}}
"""


def _same_evaluation(a: dict, b: dict) -> None:
    """Equal counts and success, the same means up to float32 rounding (a traced max_speed and a vmapped
    batch may round the last bit of a sum differently)."""
    for side in ("policy", "random_policy"):
        assert b[side].keys() == a[side].keys()
        for k, v in a[side].items():
            if v is None:  # a mean over successful episodes where none succeeded: none on both sides
                assert b[side][k] is None, k
                continue
            assert b[side][k] == (v if k in ("episodes", "success_rate") else pytest.approx(v, rel=1e-5, abs=1e-6)), k


@pytest.mark.slow
def test_a_table_in_one_program_stops_continues_and_ends_as_its_cells_alone(optimized, tmp_path, capsys, monkeypatch):
    """Two cells (max_speed and reward traced) in one program, stopped by time_limit after the first
    chunk, continued by the same command: the cell with the defaults ends as the same config trained
    alone by `driver.train` ends. Both cells are evaluated as lanes of one call, with the figures each
    gets evaluated alone; the planners' paths are solved once per configuration set and read back.
    At full optimisation, as the commands compile: at XLA's lowest level the lane of max_speed 0.3 of
    this program turns non-finite on some CPUs (an AMD EPYC, jax 0.10.2), while at the full level the
    same program gives that cell's run alone to float32 rounding."""
    from mjxrl import distributed, evaluation, reproduction, smoothness
    from tests.conftest import _train

    tiny_panda_run = _train(tmp_path / "alone", TINY_PANDA)
    train = ", ".join([*TINY_PANDA[2:], "checkpoint_every=1"])
    path = tmp_path / "tiny.yaml"
    path.write_text(TABLE.format(train=train))
    args = dict(table=str(path), scale="smoke", runs=tmp_path / "runs", out=tmp_path / "out")
    cells = tmp_path / "runs" / "tiny" / "smoke" / "panda" / "sac"
    ours, other = cells / "ours" / "seed0", cells / "other" / "seed0"
    ours.mkdir(parents=True)  # as a call killed before the cell's first checkpoint leaves it
    (ours / "metrics.csv").write_text("env_steps\n16\n")
    first = reproduction.reproduce(reproduction.ReproduceArgs(**args, time_limit=1e-3), distributed.console())
    assert "2 cells in 1 program(s)" in capsys.readouterr().err
    assert [c["status"] for c in first["cells"]] == ["stopped", "stopped"] and first["rows"] == []
    assert sorted(p.name for p in (other / "checkpoints").iterdir()) == [
        "32"
    ]  # saved at the stop (the first chunk: the warm-up)
    record = reproduction.reproduce(reproduction.ReproduceArgs(**args))  # the library, given no console: silent
    said = capsys.readouterr().err
    assert "training" not in said and "evaluating" not in said and "steps" not in said, said
    assert [c["status"] for c in record["cells"]] == ["evaluated", "evaluated"]
    saved = json.loads((tmp_path / "out" / "tiny_smoke.json").read_text())
    assert saved["cells"] == record["cells"] and saved["table"] == "tiny" and saved["scale"] == "smoke"
    assert [r["row"] for r in saved["rows"]] == ["ours", "other"]
    for r, cell in zip(saved["rows"], (ours, other), strict=True):
        assert r["seeds"] == 1 and r["rho_find"] == json.loads((cell / "evaluation.json").read_text())["rho_find"]
    rows = [int(r["env_steps"]) for r in csv.DictReader((other / "metrics.csv").open())]
    assert rows == [32, 64], "the resumed cell continued from its checkpoint, no chunk repeated"
    # the cell with the defaults is the run alone (resumed in between, in a program of two cells)
    a = json.loads((tiny_panda_run / "train_eval.json").read_text())
    b = json.loads((ours / "train_eval.json").read_text())
    assert b["cells_in_program"] == 2 and b["env_steps"] == a["env_steps"] == 64
    _same_evaluation(a, b)
    rows_a, rows_b = _rows(tiny_panda_run), _rows(ours)
    assert [r["env_steps"] for r in rows_b] == [r["env_steps"] for r in rows_a]
    for ra, rb in zip(rows_a, rows_b, strict=True):
        assert ra.keys() == rb.keys()
        for k in ra:
            x, y = ra[k], rb[k]
            assert (x == y == "") or float(y) == pytest.approx(float(x), rel=1e-4, abs=1e-5), (k, x, y)
    c = json.loads((other / "train_eval.json").read_text())
    assert c["policy"] != b["policy"], "the other cell's settings reached the program"
    assert yaml.safe_load((other / "config.yaml").read_text())["env"]["reward"] == "cartes"
    assert "| panda | sac | ours |" in (tmp_path / "out" / "tiny_smoke.md").read_text()
    assert (tmp_path / "out" / "tiny_smoke_curves.png").stat().st_size > 10_000
    again = reproduction.reproduce(reproduction.ReproduceArgs(**args))  # nothing left to do: read back
    assert again["rows"] == record["rows"]
    here = jax.devices()[0].device_kind
    assert [c["device"] for c in record["cells"]] == [here, here], "each cell records the card that evaluated it"
    shutil.move(ours, tmp_path / "away")  # the JSON came back from another machine; this cell's run did not
    table = tmp_path / "out" / "tiny_smoke.json"
    shipped = json.loads(table.read_text())
    shipped["cells"][0]["device"] = "another card"
    table.write_text(json.dumps(shipped))
    carried = reproduction.reproduce(reproduction.ReproduceArgs(**args))
    assert not ours.exists(), "a cell the JSON holds evaluated is not trained again"
    assert carried["cells"] == shipped["cells"] and carried["rows"] == record["rows"]
    assert f"Cells evaluated on: another card (1), {here} (1)." in (tmp_path / "out" / "tiny_smoke.md").read_text()
    shutil.move(tmp_path / "away", ours)
    plans = tmp_path / "runs" / "tiny" / "smoke" / "plans"
    assert len(list(plans.glob("rrt_*.npz"))) == 2, "two speeds, two sets of start configurations, each solved once"

    def no_planning(*_):
        raise AssertionError("a solved batch was planned again")

    monkeypatch.setattr(smoothness.batches, "solve_batches", no_planning)
    for cell in (ours, other):
        sizes = evaluation.protocol("panda").sizes(n_configs=2, repeats=2, safety_configs=2, batch=8)
        alone = evaluation.evaluate_run(cell, evaluation.Settings(protocol=sizes, planners=("rrt",)), plans=plans)
        lane = json.loads((cell / "evaluation.json").read_text())
        for k in ("rho_find", "rho_collide", "configs_found", "mean_jd_success", "mean_cd_success", "reward"):
            assert lane[k] == (
                alone[k] if alone[k] is None or isinstance(alone[k], str) else pytest.approx(alone[k])
            ), k
        assert lane["per_config"] == pytest.approx(alone["per_config"], nan_ok=True)
        same = ("planners", "configs_compared", "planner_success", "rho_joint", "rho_cartesian")
        assert {k: lane["smoothness"][k] for k in same} == {k: alone["smoothness"][k] for k in same}
        assert lane["smoothness"]["planner_median_jd"] == alone["smoothness"]["planner_median_jd"]


def test_reproduce_refuses_bad_input_in_one_line(tmp_path, capsys):
    from mjxrl import reproduce

    assert reproduce.main(["table=nope"]) == 2
    assert "unknown table 'nope'; tables: primitives, primitives_noise, safety, smoothness" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text(TABLE.format(train="algo.num_envz=4"))
    assert reproduce.main([f"table={bad}", "scale=smoke", f"runs={tmp_path}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cell panda/sac/ours/seed0" in err[0] and "num_envz" in err[0], err
    corrupt = tmp_path / "corrupt.yaml"
    corrupt.write_text("envs: [panda\nalgos: sac: td3\n")
    assert reproduce.main([f"table={corrupt}", "scale=smoke"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not valid YAML" in err[0], err
    good = tmp_path / "tiny.yaml"
    good.write_text(TABLE.format(train="algo.num_envs=4"))
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "tiny_smoke.json").write_text('{"cells": [{"run_dir": "/a/shipped/figure"}]}')
    argv = [f"table={good}", "scale=smoke", f"runs={tmp_path}", f"out={tmp_path / 'out'}"]
    assert reproduce.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not this table's own; pass overwrite=true" in err[0], err
    assert (tmp_path / "out" / "tiny_smoke.json").read_text().startswith('{"cells": [{"run_dir": "/a/')
    for mine in ({"tiny_smoke.json": '{"mine": true}'}, {"tiny_smoke.md": "mine"}, {"tiny_smoke_curves.png": "x"}):
        theirs = tmp_path / "theirs"
        theirs.mkdir()
        for file, text in mine.items():
            (theirs / file).write_text(text)
        assert reproduce.main([f"table={good}", "scale=smoke", f"runs={tmp_path}", f"out={theirs}"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "pass overwrite=true to replace, or out=DIR" in err[0], err
        assert all((theirs / f).read_text() == t for f, t in mine.items())
        assert sorted(p.name for p in theirs.iterdir()) == sorted(mine)
        for file in mine:
            (theirs / file).unlink()
        theirs.rmdir()
    assert reproduce.main(["table=safety", "scale=huge"]) == 2
    assert "scale must be one of gpu, cpu, smoke" in capsys.readouterr().err
    assert reproduce.main(["table=primitives", "rows=no_payload,heavy"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: table primitives (gpu) has no row 'heavy'; its rows: no_payload, payload, conditioned"], err


def _restricted(tmp_path, key: str, given: dict, table: dict) -> list:
    """The cells of `table` with `scales.smoke.<key>` = `given`, after the file reads back as written."""
    table["scales"]["smoke"][key] = given
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(table))
    assert reproduction.load_table(str(path)) == table
    return reproduction.cells(table, "tiny", "smoke", tmp_path)


def _refused(tmp_path, key: str, table: dict, bad: tuple, names: str, wrong_type, mapping: str) -> None:
    """Each of `bad` (a value of `key`, the name its error quotes) refused by `cells`, and a wrong type by
    `load_table`."""
    from mjxrl.errors import UsageError

    for value, named in bad:
        table["scales"]["smoke"][key] = value
        with pytest.raises(UsageError, match=f"{key} names {named}, not one of its {names}"):
            reproduction.cells(table, "tiny", "smoke", tmp_path)
    table["scales"]["smoke"][key] = wrong_type
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(table))
    with pytest.raises(UsageError, match=f"scales.smoke.{key} must be a mapping of {mapping}"):
        reproduction.load_table(str(path))


def test_algo_rows_trains_an_algorithm_on_the_rows_it_names_and_refuses_others(tmp_path):
    table = yaml.safe_load(TABLE.format(train="algo.num_envs=4"))
    table["algos"] = ["sac", "td3"]
    cells = _restricted(tmp_path, "algo_rows", {"td3": ["other"]}, table)
    assert [(c.algo, c.row) for c in cells] == [("sac", "ours"), ("sac", "other"), ("td3", "other")]
    assert cells[2].cfg.env.reward == "cartes"
    bad = (({"ppo": ["ours"]}, "'ppo'"), ({"td3": ["nope"]}, "'nope'"))
    _refused(tmp_path, "algo_rows", table, bad, "algos or rows", {"td3": "other"}, "algorithms to lists of row")


def test_row_envs_trains_a_row_in_the_envs_it_names_and_refuses_others(tmp_path):
    table = yaml.safe_load(TABLE.format(train="algo.num_envs=4"))
    table["envs"] = ["panda", "panda_pole"]
    cells = _restricted(tmp_path, "row_envs", {"other": ["panda_pole"]}, table)
    assert [(c.env, c.row) for c in cells] == [("panda", "ours"), ("panda_pole", "ours"), ("panda_pole", "other")]
    assert cells[2].cfg.env.reward == "cartes" and cells[2].cfg.env_name == "panda_pole"
    bad = (({"nope": ["panda"]}, "'nope'"), ({"other": ["panda_wall"]}, "'panda_wall'"))
    _refused(tmp_path, "row_envs", table, bad, "rows or envs", {"other": "panda_pole"}, "row names to lists of envs")


def test_the_shipped_tables_load_and_group_as_their_comments_say(tmp_path):
    """(cells, programs) of every shipped table at every scale: a change that splits a program shows."""
    from mjxrl import reproduction

    expected = {
        ("safety", "gpu"): (72, 4),  # one program per algorithm and row: six scenes x three seeds its lanes
        ("safety", "cpu"): (12, 1),  # both rows' six scenes: one program (the same networks)
        ("safety", "smoke"): (8, 2),
        ("smoothness", "gpu"): (144, 4),  # one per algorithm
        # SAC on its 12 rows at 0.1 and 0.2, its 8 at 1.0 and its shaped 0.1 rows (their budgets), the others on two
        ("smoothness", "cpu"): (30, 6),
        ("smoothness", "smoke"): (2, 1),
        ("primitives", "gpu"): (9, 3),
        ("primitives", "cpu"): (3, 3),  # SAC on the three rows, a program each (their models differ)
        ("primitives", "smoke"): (3, 3),
        ("primitives_noise", "gpu"): (12, 4),
        ("primitives_noise", "smoke"): (4, 4),
    }
    for (name, scale), (n_cells, n_programs) in expected.items():
        table = reproduction.load_table(name)
        assert set(table["scales"]) == {s for n, s in expected if n == name}, name
        cs = reproduction.cells(table, name, scale, tmp_path)
        assert (len(cs), len(program.plan([c.cfg for c in cs]))) == (n_cells, n_programs), (name, scale)
    prim = reproduction.cells(reproduction.load_table("primitives"), "primitives", "gpu", tmp_path)
    one = reproduction.cells(reproduction.load_table("primitives"), "primitives", "gpu", tmp_path, ("payload",))
    assert [(c.row, c.seed) for c in one] == [("payload", 0), ("payload", 1), ("payload", 2)]
    assert one[0].cfg.run_dir == prim[3].cfg.run_dir  # the row's cells keep their directories
    assert {c.row: c.cfg.env.payload_max for c in prim} == {"no_payload": 0.0, "payload": 0.0, "conditioned": 5.0}


TWO_SEEDS = """
name: two_seeds
envs: [omni_primitive]
algos: [ppo]
seeds: [0]
rows:
  pair: [seeds=2]
scales:
  smoke:
    train: [{train}]
    protocol: {{runs: 2}}
"""


@pytest.mark.slow
def test_a_table_row_of_two_seeds_trains_both_and_the_first_is_the_run_alone(tiny_omni_run, tmp_path):
    """`seeds=K` in a table's row trains K seeds in its cell (two lanes of one program); seed 0 of them
    ends as the same config trained alone with seeds=1 (tiny_omni_run)."""
    from mjxrl import reproduction
    from tests.conftest import TINY_OMNI

    path = tmp_path / "two.yaml"
    path.write_text(TWO_SEEDS.format(train=", ".join(TINY_OMNI[2:])))
    record = reproduction.reproduce(
        reproduction.ReproduceArgs(table=str(path), scale="smoke", runs=tmp_path / "runs", out=tmp_path / "out")
    )
    assert [c["status"] for c in record["cells"]] == ["evaluated"]
    cell = tmp_path / "runs" / "two_seeds" / "smoke" / "omni_primitive" / "ppo" / "pair" / "seed0"
    result = json.loads((cell / "train_eval.json").read_text())
    assert result["policy"]["seeds"] == 2 and len(result["per_seed"]) == 2
    assert result["per_seed"][0] != result["per_seed"][1], "two seeds, not one twice"
    assert {"return_seed0", "return_seed1"} <= set(next(csv.DictReader((cell / "metrics.csv").open())))
    alone = json.loads((tiny_omni_run / "train_eval.json").read_text())
    _same_evaluation(
        {"policy": alone["policy"], "random_policy": alone["random_policy"]},
        {"policy": result["per_seed"][0], "random_policy": result["random_policy"]},
    )


def test_plan_true_prints_the_programs_and_runs_nothing(tmp_path, capsys):
    from mjxrl import reproduce

    argv = ["table=smoothness", "plan=true", f"runs={tmp_path / 'runs'}", f"out={tmp_path / 'out'}"]
    assert reproduce.main(argv) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "table smoothness (gpu): 144 cells in 4 program(s):", out[0]
    programs = [line for line in out if line.startswith("  [")]
    assert len(programs) == 4 and "36 cells x 1 seed(s) = 36 lanes" in programs[0], programs
    assert "traced: max_speed, reward" in programs[0] and "no earlier run" in out[2]
    assert not (tmp_path / "runs").exists() and not (tmp_path / "out").exists()


def test_a_scale_of_host_devices_splits_the_cpu_of_its_own_process_and_devices_1_keeps_one(tmp_path):
    """`host_devices: 2` in a scale: `python -m mjxrl.reproduce` (its process' own command) starts JAX on
    two host devices and lays each program over them; `devices=1` keeps one; a call from a test (this
    process, JAX started) resolves `auto` to the devices it has."""
    import os
    import subprocess
    import sys

    table = yaml.safe_load((reproduction.TABLES / "smoothness.yaml").read_text())
    assert table["scales"]["cpu"]["host_devices"] == 2 and "host_devices" not in table["scales"]["gpu"]
    table["scales"]["smoke"]["host_devices"] = 2
    path = tmp_path / "split.yaml"
    path.write_text(yaml.safe_dump(table))
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}  # as a fresh process would start

    def first_line(*extra):
        argv = [sys.executable, "-m", "mjxrl.reproduce", f"table={path}", "scale=smoke", "plan=true", *extra]
        done = subprocess.run(argv + [f"runs={tmp_path / 'runs'}"], capture_output=True, text=True, env=env)
        assert done.returncode == 0, done.stderr
        return done.stdout.splitlines()[0]

    assert first_line() == "table split (smoke, each program over 2 devices): 2 cells in 1 program(s):"
    assert first_line("devices=1") == "table split (smoke): 2 cells in 1 program(s):"
    assert reproduction.resolve_devices(table, "smoke", "auto") == str(min(2, jax.local_device_count()))
    assert reproduction.resolve_devices(table, "gpu", "auto") == "1"
    assert reproduction.resolve_devices(table, "smoke", "3") == "3"
    assert reproduction.host_devices(table, "nope") == 1


@pytest.mark.parametrize(
    "where, value",
    [
        (("seeds",), 1),
        (("seeds",), [0, "one"]),
        (("envs",), "panda"),
        (("algos",), [1, 2]),
        (("rows",), ["ours"]),
        (("rows", "ours"), "env.shaping=10"),
        (("scales",), []),
        (("scales", "cpu"), "fast"),
        (("scales", "cpu", "train"), "algo.num_envs=16"),
        (("scales", "cpu", "seeds"), 0),
        (("scales", "cpu", "rows"), 3),
        (("scales", "cpu", "protocol"), [100]),
        (("scales", "cpu", "algo_train"), {"sac": "algo.num_envs=8"}),
        (("scales", "cpu", "host_devices"), 0),
        (("scales", "cpu", "host_devices"), "two"),
    ],
)
def test_a_table_file_entry_of_the_wrong_type_is_one_line_naming_it(tmp_path, where, value, capsys):
    """The shipped safety table with one entry of the wrong type: one line naming the entry, exit 2."""
    from mjxrl import reproduce

    table = yaml.safe_load((reproduction.TABLES / "safety.yaml").read_text())
    node = table
    for key in where[:-1]:
        node = node[key]
    node[where[-1]] = value
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(table))
    assert reproduce.main([f"table={path}", "scale=cpu", f"runs={tmp_path}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {path}: {'.'.join(where)} must be "), err
    assert err[0].endswith(f"got {value!r}"), err


def test_a_table_of_pending_cells_is_continued_and_a_foreign_one_refused(tmp_path):
    """The table's JSON of an earlier call lists cells not started yet (no run directory): it is the
    table's own, and the next call continues it; a cell that ran but whose directory is gone, or one
    outside the run root, makes it someone else's."""
    from mjxrl import reproduction
    from mjxrl.cli import UsageError

    root = tmp_path / "runs" / "tiny" / "smoke"
    (root / "a").mkdir(parents=True)
    path = tmp_path / "tiny_smoke.json"

    def check(cells):
        path.write_text(json.dumps({"table": "tiny", "cells": cells}))
        reproduction._check_output(path, root, False, "tiny")

    check([{"run_dir": str(root / "a"), "status": "evaluated"}, {"run_dir": str(root / "b"), "status": "pending"}])
    check([{"run_dir": str(root / "c"), "status": "evaluated", "evaluation": {"rho_find": 1.0}}])  # another machine's
    for bad in (
        [{"run_dir": str(root / "b"), "status": "stopped"}],
        [{"run_dir": str(root / "b"), "status": "evaluated"}],  # said evaluated, with no evaluation and no run
        [{"run_dir": str(tmp_path / "elsewhere"), "status": "pending"}],
    ):
        with pytest.raises(UsageError, match="not this table's own"):
            check(bad)
    path.write_text(json.dumps({"table": "other", "cells": []}))
    with pytest.raises(UsageError, match="not this table's own"):
        reproduction._check_output(path, root, False, "tiny")


def test_a_table_reports_the_first_chunk_that_reached_the_training_success(tmp_path):
    """From a cell's metrics.csv: the env steps and wall time of the first chunk whose training success
    is >= 0.99 (a chunk where no episode ended, an empty cell, is not one); none where it never was."""
    from mjxrl import reproduction

    run = tmp_path / "cell"
    run.mkdir()
    (run / "metrics.csv").write_text(
        "env_steps,wall_time,success_rate\n30000,100.5,0.5\n60000,190.0,\n90000,280.25,0.992\n120000,370.0,0.98\n"
    )
    assert reproduction._reached(run) == (90000, 280.25)
    assert reproduction._reached(run, 0.995) is None
    assert reproduction._reached(tmp_path / "nothing") is None
    record = {
        "table": "t",
        "scale": "cpu",
        "device": {"device_kind": "cpu"},
        "date": "2026-12-21",
        "cells": [{"evaluation": {}}],
        "rows": [
            {
                "env": "panda",
                "algo": "sac",
                "row": "ours",
                "seeds": 2,
                "diverged": 0,
                "rho_find": 1.0,
                "rho_find_std": 0.0,
                "reached": 1,
                "steps_to_reached": 90000.0,
                "seconds_to_reached": 280.25,
            },
            {
                "env": "panda_poles",
                "algo": "sac",
                "row": "ours",
                "seeds": 1,
                "diverged": 0,
                "rho_find": 0.8,
                "rho_find_std": 0.0,
                "reached": 0,
            },
        ],
    }
    text = reproduction._markdown(record)
    assert "| panda | sac | ours | 2 | 1.000 ± 0.000 | - | 90k steps, 280 s (1 of 2) |" in text, text
    assert "| panda_poles | sac | ours | 1 | 0.800 ± 0.000 | - | not reached |" in text, text
