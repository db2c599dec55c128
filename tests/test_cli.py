"""The command line: one-line errors with exit status 2, and a tiny run that writes every output."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from mjxrl import train

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["env=nope"], "unknown env 'nope'; known: brax, omni_primitive, panda"),
        (["algo=dqn"], "unknown algo 'dqn'; known: ddpg, ppo, sac, td3"),
        (["env.bogus=1"], "unknown config key 'env.bogus'; env 'panda' has: max_speed"),
        (["bogus=1"], "unknown config key 'bogus'; top-level keys: seed"),
        (["algo.num_envs=0"], "algo.num_envs must be > 0, got 0"),
        (["algo.num_envs=many"], "algo.num_envs must be an integer, got 'many'"),
        (["seed=1", "seed=2"], "seed is given twice (seed=1, seed=2); give it once"),
        (["env.shaping=0", "algo=td3", "env.shaping=5"], "env.shaping is given twice (env.shaping=0, env.shaping=5)"),
        (["algo.total_steps=1e15"], "algo.total_steps must be at most 2,147,483,647 in size (a 32-bit integer)"),
        (["seed=-3000000000"], "seed must be at most 2,147,483,647 in size (a 32-bit integer), got '-3000000000'"),
        (["algo.total_steps=inf"], "algo.total_steps must be an integer, got 'inf'"),
        (["algo.learning_rate=nan"], "algo.learning_rate must be a finite number, got 'nan'"),
        (["env.max_speed=1e400"], "env.max_speed must be a finite number, got '1e400'"),
        (["env.max_speed=2"], "env.max_speed must be in (0, 1], got 2.0"),
        (["env.reward=dense"], "env.reward must be one of const, joint, cartes, orient, got 'dense'"),
        (["network=huge"], "network must be one of default, thesis, got 'huge'"),
        (["seed"], "override 'seed' is not of the form key=value"),
        (["seed=0,1"], "several values sweep only as a multirun: python -m mjxrl.train -m"),
        (["algo.total_steps=100"], "algo.total_steps=100 leaves no training iteration"),
        (["algo=ppo", "algo.total_steps=100"], "algo.total_steps=100 is less than one PPO iteration of 4096"),
    ],
)
def test_bad_input_is_one_line_with_status_2(argv, expected, capsys):
    assert train.main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and expected in lines[0], lines[0]


def _cli(*args, cwd):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "mjxrl.train", *args], cwd=cwd, env=env, capture_output=True, text=True
    )


def test_bad_input_exits_2_without_traceback_from_the_shell(tmp_path):
    proc = _cli("env=nope", cwd=tmp_path)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.strip().count("\n") == 0, proc.stderr
    assert not (tmp_path / "outputs").exists(), "a refused run writes nothing"


def test_help_lists_the_groups(capsys):
    assert train.main(["--help"]) == 0
    assert "env=panda" in capsys.readouterr().out


def test_readme_test_command_is_what_ci_runs():
    readme = (ROOT / "README.md").read_text()
    quick = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    commands = [line for line in re.findall(r"```(?:bash)?\n(.*?)```", quick, re.S)[0].splitlines() if line.strip()]
    assert len(commands) == 2, commands
    assert "python -m mjxrl.train env=panda algo=sac" in commands[0]
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line and not line.startswith("#")]
    assert commands[1] in ci, (commands[1], ci)


def test_the_run_directory_is_our_own_key_and_hydras_name_reads_as_it_with_a_note(tmp_path, capsys):
    from mjxrl import config

    assert config.load([f"run_dir={tmp_path / 'a'}"]).run_dir == tmp_path / "a"
    assert capsys.readouterr().err == ""
    assert config.load([f"hydra.run.dir={tmp_path / 'b'}"]).run_dir == tmp_path / "b"
    note = capsys.readouterr().err.strip().splitlines()
    assert note == ["note: hydra.run.dir is now run_dir; hydra.run.dir is read as run_dir for one release"], note
    assert str(config.load([]).run_dir).startswith("outputs/")
    # a key given twice takes its last value (a table's row overrides its scale's settings so)
    assert config.load(["algo.num_envs=4", "algo.num_envs=8"]).algo.num_envs == 8


def test_python_m_mjxrl_lists_the_commands_and_every_command_says_its_version():
    """`python -m mjxrl` names each command of `mjxrl.COMMANDS` with its docstring's first line; the
    package and each command answer `--version` with pyproject's version; an unknown command is one line."""
    import importlib
    import tomllib

    from mjxrl import COMMANDS

    expected = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    run = lambda *a: subprocess.run([sys.executable, "-m", "mjxrl", *a], capture_output=True, text=True, env=env)  # noqa: E731
    listed = run()
    assert listed.returncode == 0 and listed.stdout.startswith(f"mjxrl {expected}:"), listed
    for name in COMMANDS:
        module = importlib.import_module(f"mjxrl.{name}")
        line = next(x for x in listed.stdout.splitlines() if x.split()[:1] == [name])
        assert line.split(None, 1)[1] == module.__doc__.strip().splitlines()[0], line
    assert run("--version").stdout == f"mjxrl {expected}\n"
    bogus = run("bogus")
    assert bogus.returncode == 2 and bogus.stdout == ""
    assert bogus.stderr == f"error: unknown command 'bogus'; commands: {', '.join(COMMANDS)}\n"


@pytest.mark.parametrize("name", ["train", "evaluate", "export", "plan", "navigate", "plot", "reproduce"])
def test_every_command_answers_version(name, capsys):
    import importlib
    import tomllib

    expected = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert importlib.import_module(f"mjxrl.{name}").main(["--version"]) == 0
    assert capsys.readouterr().out == f"mjxrl {expected}\n"


def test_the_repository_has_the_license_its_package_names():
    import tomllib

    named = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["license"]["text"]
    text = (ROOT / "LICENSE").read_text()
    assert named == "Apache-2.0" and "Apache License" in text and "Version 2.0, January 2004" in text
    assert "END OF TERMS AND CONDITIONS" in text


@pytest.mark.parametrize(
    "text, expected",
    [
        ("a: [1\n", "is not a readable run config (while parsing a flow sequence)"),
        ("- 1\n- 2\n", "is not a run config (a mapping of the run's settings), got list"),
        ("env: {name: panda}\nrun: 3\n", "is not a run config this version reads (KeyError: 'algo')"),
    ],
)
def test_a_corrupt_run_config_is_one_line(tmp_path, text, expected, capsys):
    from mjxrl import evaluate

    (tmp_path / "config.yaml").write_text(text)
    assert evaluate.main([f"run={tmp_path}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0] == f"error: {tmp_path / 'config.yaml'} {expected}" + (
        "; was it written by python -m mjxrl.train?" if "readable" in expected else ""
    ), err


def test_a_run_dir_that_is_a_file_is_one_line(tmp_path, capsys):
    mine = tmp_path / "notes.txt"
    mine.write_text("mine")
    assert train.main([f"run_dir={mine}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: run_dir={mine} is a file, not a directory; choose a directory for the run"], err
    assert mine.read_text() == "mine"


def test_a_figure_path_of_the_wrong_kind_is_one_line(tmp_path, capsys):
    from mjxrl import plot

    note = tmp_path / "notes.txt"
    note.write_text("mine")
    for out, expected in [
        (tmp_path, f"out={tmp_path} is a directory; name the figure's file (out={tmp_path}/curves.png)"),
        (tmp_path / "curves.txt", f"out must name a .png, .pdf, .svg, .jpg file, got '{tmp_path / 'curves.txt'}'"),
        (note / "c.png", f"out={note / 'c.png'} lies under {note}, which is a file"),
    ]:
        assert plot.main([f"runs={tmp_path}", f"out={out}"]) == 2
        assert capsys.readouterr().err.strip().splitlines() == [f"error: {expected}"]
    assert note.read_text() == "mine"


def _bad_values(annotation) -> list[str]:
    """Words no field of this type allows: of the wrong type, and numbers beyond any field's range."""
    from mjxrl import cli

    kind, _ = cli._inner(annotation)
    return {bool: ["maybe"], int: ["x1", "1.5", str(2**40)], float: ["x1", "inf", "nan"]}.get(kind, [])


def _commands():
    """(command, spec, sections, words it needs) of every command but `train`, from the doors' own parse."""
    from mjxrl import evaluate, export, navigation, plan, plot, reproduction
    from mjxrl.registry import ENVS
    from planners import grid_vi
    from planners.sampling import PlannerConfig

    sizes = dict.fromkeys(ENVS.get(e).evaluation.sizes for e in ENVS.names())  # each protocol's keys
    return [
        *[("evaluate", evaluate.EvaluateArgs, {"planner": PlannerConfig(), "protocol": k()}) for k in sizes],
        ("export", export.ExportArgs, {}),
        ("navigate", navigation.NavigateArgs, {"grid": grid_vi.GridConfig()}),
        ("plan grid", plan.GridArgs, {"grid": grid_vi.GridConfig()}),
        ("plan panda", plan.PandaArgs, {"planner": PlannerConfig()}),
        ("plot", plot.PlotArgs, {}),
        ("reproduce", reproduction.ReproduceArgs, {}),
    ]


def test_every_field_of_every_command_refuses_a_bad_value_naming_its_key():
    """Generated from the config dataclasses (a new field is covered without a new test): every
    boolean, integer and number field of every command, env and algorithm given a value of the wrong
    type or beyond any range is a UsageError naming the key, never another exception."""
    import dataclasses
    import typing

    from mjxrl import cli, config
    from mjxrl.registry import ALGOS, ENVS

    tried = 0

    def refused(key: str, run) -> None:
        nonlocal tried
        with pytest.raises(cli.UsageError) as caught:
            run()
        assert key in str(caught.value) and "\n" not in str(caught.value), (key, str(caught.value))
        tried += 1

    def fields(cls):
        hints = typing.get_type_hints(cls)
        return [(f.name, hints[f.name]) for f in dataclasses.fields(cls)]

    for name, kind in fields(config.RunConfig):
        for bad in _bad_values(kind):
            refused(name, lambda w=f"{name}={bad}": config.load([w]))
    for env in ENVS.names():
        for name, kind in fields(ENVS.get(env).config):
            for bad in _bad_values(kind):
                key = f"env.{name}"
                refused(key, lambda w=f"{key}={bad}", env=env: config.load([f"env={env}", w]))
    for algo in ALGOS.names():
        for name, kind in fields(ALGOS.get(algo).config):
            for bad in _bad_values(kind):
                key = f"algo.{name}"
                refused(key, lambda w=f"{key}={bad}", algo=algo: config.load([f"algo={algo}", w]))
    for _, spec, sections in _commands():
        needed = [f.name for f in dataclasses.fields(spec) if f.default is cli.REQUIRED]  # given: a path
        keys = [(f"{n}", k) for n, k in fields(spec)]
        keys += [(f"{s}.{n}", k) for s, default in sections.items() for n, k in fields(type(default))]
        for key, kind in keys:
            words = [f"{n}=x" for n in needed if n != key]
            for bad in _bad_values(kind):
                run = lambda w=[*words, f"{key}={bad}"], spec=spec, sections=sections: cli.parse(spec, w, sections)  # noqa: E731
                refused(key, run)
    assert tried > 300, tried


@pytest.mark.parametrize(
    "command, words",
    [
        ("plan", ["panda", "n=2", "out=OUT/x.json"]),
        ("navigate", ["map=envs/omni/maps/lab.txt", "n=1", "out=OUT/nav"]),
        ("evaluate", ["run=TMP/none", "out=OUT/e.json"]),
        ("plot", ["runs=TMP", "out=OUT/x.png"]),
        ("reproduce", ["table=safety", "scale=smoke", "runs=TMP/runs", "out=OUT/tables"]),
        ("train", ["env=panda", "run_dir=OUT/run"]),
    ],
)
@pytest.mark.parametrize("where", ["under a file", "/proc"])
def test_an_output_that_cannot_be_written_is_refused_before_the_work(
    tmp_path, capsys, monkeypatch, command, words, where
):
    """Checked first, one line (was a traceback at the end of the work: 47 s of `plan panda`)."""
    import importlib

    blocker = tmp_path / "a_file"
    blocker.write_text("")
    out = str(blocker) if where == "under a file" else "/proc"
    monkeypatch.chdir(ROOT)
    words = [w.replace("OUT", out).replace("TMP", str(tmp_path)) for w in words]
    main = importlib.import_module(f"mjxrl.{command}").main
    assert main(words) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ("which is a file" in err[0] or "cannot write under /proc" in err[0]), err


@pytest.mark.parametrize(
    "text, expected",
    [
        ('{"starts": 3}', "expected {'problems'"),
        ("nope", "expected {'problems'"),
        ('{"problems": []}', "'problems' must be a non-empty list"),
        ('{"problems": [{"start": [0, 0, 0, 0, 0, 0, 0]}]}', "problem 0 has no 'target'"),
        ('{"problems": [{"start": [1, 2], "target": [0, 0, 0]}]}', "problem 0's start must be 7 numbers, got [1, 2]"),
        ('{"problems": [{"start": ["a", 0, 0, 0, 0, 0, 0], "target": [0, 0, 0]}]}', "problem 0's start must be 7"),
        ('{"problems": [{"start": [0, 0, 0, 0, 0, 0, 0], "target": [0, 0, "nan"]}]}', "problem 0's target must be 3"),
        (
            '{"problems": [{"start": [0, 0, 0, 0, 0, 0, 0], "target": [0, 0, 1], "boxes": [[1, 2]]}]}',
            "boxes must be N x 6",
        ),
        ('{"problems": [{"start": [0, 0, 0, 0, 0, 0, 0], "target": [0, 0, 1], "floor": "low"}]}', "floor must be"),
    ],
)
def test_a_careless_problems_file_is_one_line_naming_the_problem(tmp_path, capsys, text, expected):
    from mjxrl import plan

    path = tmp_path / "problems.json"
    path.write_text(text)
    assert plan.main(["panda", f"problems={path}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0], err


@pytest.mark.parametrize(
    "lines, expected",
    [
        ({"resolution": "abc"}, "resolution must be a number, got 'abc'"),
        ({"origin": 5}, "origin must be a list [x, y, yaw], got 5"),
        ({"occupied_thresh": "high"}, "occupied_thresh must be a number, got 'high'"),
        ({"free_thresh": 3}, "must be in [0, 1]"),
        ({"negate": "yes"}, "negate must be 0 or 1"),
    ],
)
def test_a_careless_ros_map_is_one_line_naming_the_key(tmp_path, lines, expected):
    import yaml

    from planners import maps

    (tmp_path / "m.pgm").write_text("P2\n2 2\n255\n0 0 0 0\n")
    meta = {"image": "m.pgm", "resolution": 0.05, "origin": [0, 0, 0], "occupied_thresh": 0.65, "free_thresh": 0.2}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump({**meta, **lines}))
    with pytest.raises(maps.MapError) as caught:
        maps.load(tmp_path / "m.yaml")
    assert expected in str(caught.value) and "\n" not in str(caught.value), str(caught.value)
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(meta))
    assert maps.load(tmp_path / "m.yaml").occupied.shape == (1, 1)
