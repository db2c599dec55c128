"""The command line: one-line errors with exit status 2, and a tiny run that writes every output."""

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from mjxrl import train

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["env=nope"], "unknown env 'nope'; known: brax, panda"),
        (["algo=dqn"], "unknown algo 'dqn'; known: ddpg, ppo, sac, td3"),
        (["env.bogus=1"], "unknown config key 'env.bogus'; env 'panda' has: max_speed"),
        (["bogus=1"], "unknown config key 'bogus'; top-level keys: seed"),
        (["algo.num_envs=0"], "algo.num_envs must be > 0, got 0"),
        (["algo.num_envs=many"], "algo.num_envs must be an integer, got 'many'"),
        (["env.max_speed=2"], "env.max_speed must be in (0, 1], got 2.0"),
        (["env.reward=dense"], "env.reward must be one of const, joint, cartes, orient, got 'dense'"),
        (["network=huge"], "network must be one of default, thesis, got 'huge'"),
        (["seed"], "override 'seed' is not of the form key=value"),
        (["algo.total_steps=100"], "algo.total_steps=100 leaves"),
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


def test_tiny_run_writes_every_output(tmp_path):
    run_dir = tmp_path / "run"
    proc = _cli(
        "env=panda",
        "algo=sac",
        "algo.total_steps=640",
        "algo.num_envs=8",
        "algo.learning_starts=160",
        "algo.batch_size=32",
        "algo.buffer_size=640",
        "algo.num_chunks=3",
        "eval_episodes=16",
        "checkpoint_every=2",
        "seed=3",
        "seeds=2",
        f"hydra.run.dir={run_dir}",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert config["seed"] == 3 and config["algo"]["num_envs"] == 8 and config["env"]["name"] == "panda"
    rows = list(csv.DictReader((run_dir / "metrics.csv").open()))
    assert len(rows) == 3
    assert {"env_steps", "wall_time", "return", "success_rate", "critic_loss", "actor_loss"} <= set(rows[0])
    assert {"success_rate_std", "success_rate_seed0", "success_rate_seed1", "return_seed1"} <= set(rows[0])
    mean = (float(rows[-1]["return_seed0"]) + float(rows[-1]["return_seed1"])) / 2
    assert float(rows[-1]["return"]) == pytest.approx(mean, rel=1e-6)
    steps = [int(r["env_steps"]) for r in rows]
    assert steps == sorted(steps) and steps[-1] == 640
    assert list((run_dir / "tensorboard").glob("events.out.tfevents.*"))
    saved = sorted(int(p.name) for p in (run_dir / "checkpoints").iterdir() if p.name.isdigit())
    assert saved == [480, 640], saved  # named by env steps: every 2nd chunk and the last
    result = json.loads((run_dir / "eval.json").read_text())
    assert result["eval_seed"] == 1_000_003
    assert result["random_policy"]["episodes"] == 16 and result["policy"]["seeds"] == 2
    for summary in (result["policy"], result["random_policy"], result["policy_std"], *result["per_seed"]):
        assert {"success_rate", "mean_return", "mean_jd", "mean_cd"} <= set(summary)
    assert len(result["per_seed"]) == 2 and result["per_seed"][0] != result["per_seed"][1], "seeds differ"
    per_seed_mean = np.mean([p["mean_return"] for p in result["per_seed"]])
    assert result["policy"]["mean_return"] == pytest.approx(per_seed_mean)
    assert re.search(r"steps 640/640", proc.stderr), proc.stderr  # progress lines when not a terminal


def test_readme_test_command_is_what_ci_runs():
    readme = (ROOT / "README.md").read_text()
    quick = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    commands = [line for line in re.findall(r"```(?:bash)?\n(.*?)```", quick, re.S)[0].splitlines() if line.strip()]
    assert len(commands) == 2, commands
    assert "python -m mjxrl.train env=panda algo=sac" in commands[0]
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line and not line.startswith("#")]
    assert commands[1] in ci, (commands[1], ci)
