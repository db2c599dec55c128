"""Sweeps as one program (`mjxrl.sweeps`): cells that differ in seed and traceable env keys share one
compiled program and each ends as it ends run alone; everything else splits the groups; bad input in
any cell fails before anything runs."""

import csv
import json

import pytest
import yaml

from mjxrl import config, sweeps, train
from tests.conftest import TINY_PANDA

VOLATILE = {"wall_time", "steps_per_second"}


def _rows(run_dir):
    with (run_dir / "metrics.csv").open() as f:
        return [{k: v for k, v in r.items() if k not in VOLATILE} for r in csv.DictReader(f)]


@pytest.mark.slow
def test_a_cell_of_a_vmapped_sweep_ends_as_it_ends_alone(tiny_panda_run, tmp_path, capsys):
    root = tmp_path / "sweep"
    argv = ["-m", *TINY_PANDA, "seed=0,1", "env.max_speed=0.2,0.3", "env.reward=joint,cartes"]
    assert train.main([*argv, f"hydra.sweep.dir={root}"]) == 0
    assert "8 runs in 1 compiled program(s)" in capsys.readouterr().err
    jobs = yaml.safe_load((root / "multirun.yaml").read_text())
    (alone,) = [i for i, job in jobs.items() if {"seed=0", "env.max_speed=0.2", "env.reward=joint"} <= set(job)]
    cell = root / alone
    a = json.loads((tiny_panda_run / "train_eval.json").read_text())
    b = json.loads((cell / "train_eval.json").read_text())
    assert b["cells_in_program"] == 8 and b["env_steps"] == a["env_steps"] == 64
    # the same evaluation: equal counts and success, the same means up to float32 rounding (a traced
    # max_speed and a vmapped batch may round the last bit of a sum differently)
    for side in ("policy", "random_policy"):
        assert b[side].keys() == a[side].keys()
        for k, v in a[side].items():
            assert b[side][k] == (v if k in ("episodes", "success_rate") else pytest.approx(v, rel=1e-5, abs=1e-6)), k
    rows_a, rows_b = _rows(tiny_panda_run), _rows(cell)
    assert [r["env_steps"] for r in rows_b] == [r["env_steps"] for r in rows_a]
    for ra, rb in zip(rows_a, rows_b, strict=True):
        assert ra.keys() == rb.keys()
        for k in ra:
            x, y = ra[k], rb[k]
            assert (x == y == "") or float(y) == pytest.approx(float(x), rel=1e-4, abs=1e-5), (k, x, y)
    # the cells differ from each other (their seeds and settings reach the program)
    others = [json.loads((root / str(i) / "train_eval.json").read_text())["policy"] for i in jobs if str(i) != alone]
    assert any(o != b["policy"] for o in others)
    saved = yaml.safe_load((cell / "config.yaml").read_text())
    assert saved["seed"] == 0 and saved["env"]["max_speed"] == 0.2 and saved["run_dir"] == str(cell)
    assert sorted(p.name for p in (cell / "checkpoints").iterdir()) == ["64"]  # the last chunk's


def test_plan_groups_by_everything_but_seed_and_traceable_keys(tmp_path):
    def cfg(*overrides):
        return config.load(["env=panda", "algo=sac", *overrides, f"hydra.run.dir={tmp_path}"])

    cfgs = [
        cfg("seed=0"),
        cfg("seed=1", "env.collision_reward=-1000"),
        cfg("env.reward=orient", "env.max_speed=1.0"),
        cfg("algo=td3"),  # another algorithm
        cfg("env.max_steps=20"),  # a shape (the episode's length)
        cfg("env=panda_cuboid"),  # another scene
        cfg("env.clearance_obs=true"),  # another observation size
        cfg("seeds=2"),  # a multi-seed run trains alone
        cfg("seed=7", "env.boost=5"),
    ]
    assert sweeps.plan(cfgs) == [[0, 1, 2, 8], [3], [4], [5], [6], [7]]


def test_a_bad_key_in_any_cell_fails_before_anything_runs(tmp_path, capsys):
    root = tmp_path / "sweep"
    argv = ["-m", "env=panda,panda_nope", "algo=sac", f"hydra.sweep.dir={root}"]
    assert train.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "panda_nope" in err[0], err
    assert not root.exists()


TABLE = """
name: tiny
paper: safety
envs: [panda]
algos: [sac]
seeds: [0, 1]
rows:
  ours: []
scales:
  smoke:
    train: [{train}]
    evaluate: {{n_configs: 2, repeats: 2, safety_configs: 2, batch: 8}}
"""


@pytest.mark.slow
def test_a_table_stopped_at_its_time_limit_continues_and_writes_its_json(tmp_path):
    from mjxrl import reproduce

    train = ", ".join([*TINY_PANDA[2:], "checkpoint_every=1"])
    path = tmp_path / "tiny.yaml"
    path.write_text(TABLE.format(train=train))
    args = dict(table=str(path), scale="smoke", runs=tmp_path / "runs", out=tmp_path / "out")
    first = reproduce.reproduce(reproduce.ReproduceArgs(**args, time_limit=1e-3))
    assert [c["status"] for c in first["cells"]] == ["stopped", "stopped"] and first["rows"] == []
    cells = tmp_path / "runs" / "tiny" / "smoke" / "panda" / "sac" / "ours"
    assert sorted(p.name for p in (cells / "seed1" / "checkpoints").iterdir()) == ["48"]  # saved at the stop
    record = reproduce.reproduce(reproduce.ReproduceArgs(**args))
    assert [c["status"] for c in record["cells"]] == ["evaluated", "evaluated"]
    saved = json.loads((tmp_path / "out" / "tiny_smoke.json").read_text())
    assert saved["cells"] == record["cells"] and saved["table"] == "tiny" and saved["scale"] == "smoke"
    (row,) = saved["rows"]
    assert row["seeds"] == 2 and 0.0 <= row["rho_find"] <= 1.0 and "rho_collide_std" in row
    per_seed = [json.loads((cells / f"seed{s}" / "evaluation.json").read_text())["rho_find"] for s in (0, 1)]
    assert row["rho_find"] == pytest.approx(sum(per_seed) / 2)
    rows = [int(r["env_steps"]) for r in csv.DictReader((cells / "seed1" / "metrics.csv").open())]
    assert rows == [48, 64], "the resumed cell continued from its checkpoint, no chunk repeated"
    assert "| panda | sac | ours |" in (tmp_path / "out" / "tiny_smoke.md").read_text()
    assert (tmp_path / "out" / "tiny_smoke_curves.png").stat().st_size > 10_000
    again = reproduce.reproduce(reproduce.ReproduceArgs(**args))  # nothing left to do: read back
    assert again["rows"] == record["rows"]


def test_reproduce_refuses_bad_input_in_one_line(tmp_path, capsys):
    from mjxrl import reproduce

    assert reproduce.main(["table=nope"]) == 2
    assert "unknown table 'nope'; tables: safety" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text(TABLE.format(train="algo.num_envz=4"))
    assert reproduce.main([f"table={bad}", "scale=smoke", f"runs={tmp_path}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cell panda/sac/ours/seed0" in err[0] and "num_envz" in err[0], err
    assert reproduce.main(["table=safety", "scale=huge"]) == 2
    assert "scale must be one of gpu, cpu, smoke" in capsys.readouterr().err
