"""The CLI's run directory and exact resume: a run stopped at N, resumed (and SIGKILLed, and resumed
again) to 2N ends where an uninterrupted run to 2N ends, two seeds at a time (the same final state,
hence the same evaluation); an unreadable newest checkpoint falls back to the previous one."""

import csv
import json
import logging
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml

from mjxrl.checkpoint import Checkpointer

ROOT = Path(__file__).resolve().parents[1]
# 4 arms, 1 gradient step per iteration, chunks of 10 iterations (40 env steps) throughout.
COMMON = [
    "env=panda",
    "algo=sac",
    "algo.num_envs=4",
    "algo.learning_starts=0",
    "algo.grad_updates_per_step=1",
    "algo.batch_size=16",
    "algo.buffer_size=800",
    "network=thesis",
    "eval_episodes=16",
    "checkpoint_every=1",
    "seed=5",
    "seeds=2",
]


def _launch(run_dir, *args, cache):
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT),
        # the runs compile the same programs: share them through JAX's persistent cache
        "JAX_COMPILATION_CACHE_DIR": str(cache),
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
    }
    cmd = [sys.executable, "-m", "mjxrl.train", *COMMON, *args, f"run_dir={run_dir}"]
    return subprocess.Popen(cmd, cwd=run_dir.parent, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(proc):
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    return err


def _saved_steps(run_dir):
    directory = run_dir / "checkpoints"
    return sorted(int(p.name) for p in directory.iterdir() if p.name.isdigit()) if directory.exists() else []


def _check_run_directory(run_dir: Path, progress: str) -> None:
    """Everything the CLI contract promises in a run directory, for a two-seed run to 480 steps."""
    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert config["seed"] == 5 and config["seeds"] == 2 and config["algo"]["num_envs"] == 4
    assert config["env"]["name"] == "panda" and config["algo"]["name"] == "sac"
    rows = list(csv.DictReader((run_dir / "metrics.csv").open()))
    assert [int(r["env_steps"]) for r in rows] == list(range(40, 481, 40))
    assert {"env_steps", "wall_time", "steps_per_second", "return", "success_rate", "critic_loss"} <= set(rows[0])
    assert {"success_rate_std", "success_rate_seed0", "success_rate_seed1", "return_seed1"} <= set(rows[0])
    # episode means are over the episodes that ended in a chunk: empty where none did (50-step episodes,
    # 10 steps a chunk), the mean over seeds of those that have one
    both = [r for r in rows if r["return_seed0"] and r["return_seed1"]]
    assert both and any(not r["return_seed0"] for r in rows)
    mean = (float(both[-1]["return_seed0"]) + float(both[-1]["return_seed1"])) / 2
    assert float(both[-1]["return"]) == pytest.approx(mean, rel=1e-6)
    assert list((run_dir / "tensorboard").glob("events.out.tfevents.*"))
    assert _saved_steps(run_dir) == [440, 480]  # keep_checkpoints=2
    result = json.loads((run_dir / "train_eval.json").read_text())
    assert result["eval_seed"] == 1_000_003 and result["env_steps"] == 480
    assert result["random_policy"]["episodes"] == 16 and result["policy"]["seeds"] == 2
    for summary in (result["policy"], result["random_policy"], result["policy_std"], *result["per_seed"]):
        assert {"success_rate", "mean_return", "mean_jd", "mean_cd"} <= set(summary)
    assert len(result["per_seed"]) == 2 and result["per_seed"][0] != result["per_seed"][1], "the seeds differ"
    per_seed_mean = np.mean([p["mean_return"] for p in result["per_seed"]])
    assert result["policy"]["mean_return"] == pytest.approx(per_seed_mean)
    assert "steps 480/480" in progress, progress  # plain progress lines when not on a terminal


def _here(run_dir, *args, capsys) -> str:
    """The same command run in this process (the persistent cache and this worker's traces shared):
    its stderr."""
    from mjxrl import train

    capsys.readouterr()
    assert train.main([*COMMON, *args, f"run_dir={run_dir}"]) == 0
    return capsys.readouterr().err


@pytest.mark.slow
def test_stop_kill_resume_ends_like_an_uninterrupted_run(tmp_path, capsys):
    """The straight run, the stop and the last resume run in this process; the run that is SIGKILLed
    is a process of its own."""
    cache = tmp_path / "jax_cache"
    straight, stopped = tmp_path / "straight", tmp_path / "stopped"
    straight.mkdir()
    stopped.mkdir()
    full = ["algo.total_steps=480", "algo.num_chunks=12"]

    _check_run_directory(straight, _here(straight, *full, capsys=capsys))
    _here(stopped, "algo.total_steps=160", "algo.num_chunks=4", capsys=capsys)
    assert _saved_steps(stopped)[-1] == 160

    proc = _launch(stopped, *full, "resume=true", cache=cache)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and not any(s > 160 for s in _saved_steps(stopped)):
        time.sleep(0.02)
    assert proc.poll() is None, "the resumed run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    interrupted_at = max(_saved_steps(stopped))
    assert 160 < interrupted_at < 480, interrupted_at
    early = stopped / "train_eval.json"
    assert not early.exists() or json.loads(early.read_text())["env_steps"] == 160

    err = _here(stopped, *full, "resume=true", capsys=capsys)
    assert "resumed from the checkpoint" in err
    walls = [float(r["wall_time"]) for r in csv.DictReader((stopped / "metrics.csv").open())]
    assert walls == sorted(walls), "the resumed run's wall-time axis continues where it stopped"

    a = json.loads((straight / "train_eval.json").read_text())
    b = json.loads((stopped / "train_eval.json").read_text())
    assert a["env_steps"] == b["env_steps"] == 480
    assert a["policy"] == b["policy"], (a["policy"], b["policy"])
    assert a["per_seed"] == b["per_seed"]
    rows = (stopped / "metrics.csv").read_text().strip().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == list(range(40, 481, 40)), "one row per chunk, none repeated"


def test_refuses_to_mix_runs_in_one_directory(tmp_path, capsys):
    from mjxrl import train

    run_dir = tmp_path / "run"
    saver = Checkpointer(run_dir / "checkpoints")
    saver.save(40, {"x": jnp.zeros(2)}, {"config": {}})
    saver.close()
    assert train.main([*COMMON, "algo.total_steps=160", "algo.num_chunks=4", f"run_dir={run_dir}"]) == 2
    assert "already holds checkpoints" in capsys.readouterr().err


def test_unreadable_newest_checkpoint_falls_back_with_a_warning(tmp_path, caplog):
    state = {"w": jnp.arange(6.0).reshape(2, 3), "step": jnp.asarray(3), "empty": jnp.zeros((0, 4))}
    saver = Checkpointer(tmp_path / "ck", keep=3)
    saver.save(1, state, {"n": 1})
    saver.save(2, {**state, "w": state["w"] * 2}, {"n": 2})
    saver.close()
    for f in (tmp_path / "ck" / "2" / "state").rglob("*"):
        if f.is_file():
            f.write_bytes(b"garbage")
    with caplog.at_level(logging.WARNING):
        restored, meta, step = Checkpointer(tmp_path / "ck").restore(state)
    assert step == 1 and meta == {"n": 1}
    np.testing.assert_array_equal(restored["w"], state["w"])
    assert restored["empty"].shape == (0, 4)
    assert any("checkpoint 2" in r.getMessage() and "unreadable" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize("broken", ["missing", "truncated"])
def test_no_readable_checkpoint_gives_none(tmp_path, broken):
    saver = Checkpointer(tmp_path / "ck")
    saver.save(1, {"w": jnp.ones(3)}, {})
    saver.close()
    for f in (tmp_path / "ck" / "1" / "state").rglob("*"):
        if f.is_file():
            f.unlink() if broken == "missing" else f.write_bytes(b"")
    assert Checkpointer(tmp_path / "ck").restore({"w": jnp.ones(3)}) is None


def test_a_checkpoint_saved_on_other_devices_restores_here(tmp_path):
    """A run saved where its arrays lived on another device (a GPU, or here the last of four host
    devices in another process) restores from a shapes-only template onto this process' device."""
    script = textwrap.dedent(
        f"""
        import os
        os.environ["XLA_FLAGS"] = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4"
        import jax, jax.numpy as jnp
        from mjxrl.checkpoint import Checkpointer
        last = jax.devices()[3]
        state = {{"w": jax.device_put(jnp.arange(6.0).reshape(2, 3), last), "n": jax.device_put(jnp.asarray(7), last)}}
        saver = Checkpointer({str(tmp_path / "ck")!r})
        saver.save(5, state, {{"where": "device 3"}})
        saver.close()
        """
    )
    subprocess.run([sys.executable, "-c", script], check=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    template = {"w": jax.ShapeDtypeStruct((2, 3), jnp.float32), "n": jax.ShapeDtypeStruct((), jnp.int32)}
    restored, meta, step = Checkpointer(tmp_path / "ck").restore(template)
    assert step == 5 and meta == {"where": "device 3"}
    np.testing.assert_array_equal(restored["w"], np.arange(6.0).reshape(2, 3))
    assert int(restored["n"]) == 7 and restored["w"].devices() == {jax.devices()[0]}


def test_a_key_added_since_a_run_was_saved_reads_as_its_default(tmp_path):
    """A run saved before `algo.state_dependent_std` existed resumes under the default (False) and is
    refused under another value."""
    from mjxrl import config, runs

    cfg = config.load(["env=omni_primitive", "algo=ppo", f"run_dir={tmp_path}"])
    saved = cfg.to_dict()
    del saved["algo"]["state_dependent_std"]
    runs.check_resumable(saved, cfg)
    changed = config.load(["env=omni_primitive", "algo=ppo", "algo.state_dependent_std=true", f"run_dir={tmp_path}"])
    with pytest.raises(config.ConfigError, match="algo.state_dependent_std=False, not True"):
        runs.check_resumable(saved, changed)


def test_stop_success_ends_a_run_once_its_success_holds(tmp_path, capsys):
    """`stop_success=S stop_chunks=K`: training ends at the first chunk boundary after K chunks in a row
    whose training success (every lane's) is >= S, saved and evaluated like a run that ran to its end.
    A target within 1 m of the gripper is reached on every first step: success 1.0 in every chunk."""
    from mjxrl import train

    run_dir = tmp_path / "early"
    argv = [*COMMON[:-1], "env.distance_threshold=1.0", "algo.total_steps=200", "algo.num_chunks=5"]
    argv += ["stop_success=0.9", "stop_chunks=2", f"run_dir={run_dir}"]
    assert train.main(argv) == 0
    said = " ".join(capsys.readouterr().err.split())
    assert "stop_success: the training success held >= 0.9 for 2 chunks; stopping at 80 env steps" in said
    rows = list(csv.DictReader((run_dir / "metrics.csv").open()))
    assert [int(r["env_steps"]) for r in rows] == [40, 80] and all(float(r["success_rate"]) == 1.0 for r in rows)
    result = json.loads((run_dir / "train_eval.json").read_text())
    assert result["stopped_early"] is True and result["env_steps"] == 80
    assert result["policy"]["success_rate"] == 1.0
    assert sorted(int(p.name) for p in (run_dir / "checkpoints").iterdir())[-1] == 80
    assert train.main(["stop_success=1.5", f"run_dir={tmp_path / 'x'}"]) == 2
    assert "stop_success must be in (0, 1] or none, got 1.5" in capsys.readouterr().err


def test_stop_success_counts_a_chunk_only_once_each_env_has_ended_an_episode_in_it():
    """Early in a run the only episodes that end before the horizon are successes: a chunk in which one
    episode of 128 envs ended, a success, is not a chunk of success 1.0."""
    from mjxrl.driver import _holds

    assert not _holds(0.99, {"success_rate_min": 1.0, "episodes_min": 1.0}, num_envs=128)
    assert _holds(0.99, {"success_rate_min": 1.0, "episodes_min": 128.0}, num_envs=128)
    assert not _holds(0.99, {"success_rate_min": 0.98, "episodes_min": 900.0}, num_envs=128)
    assert not _holds(None, {"success_rate_min": 1.0, "episodes_min": 900.0}, num_envs=128)
    assert not _holds(0.99, {"success_rate_min": float("nan"), "episodes_min": float("nan")}, num_envs=4)


def test_a_program_starts_only_where_its_setup_fits_before_the_deadline():
    """A table's later program starts only while the deadline is further away than the longest setup
    and compilation of the programs before it (one that starts later is killed by a caller's hard
    limit before its first checkpoint), and never after a program stopped."""
    from mjxrl.driver import _may_start

    done = {"status": "finished", "setup_seconds": 100.0, "compile_seconds": 30.0}
    assert _may_start(1000.0, 0.0, [None, None])  # nothing seen: any time before the deadline
    assert not _may_start(1000.0, 1000.0, [None])
    assert _may_start(1000.0, 869.0, [done, None])  # 131 s left, 130 s needed
    assert not _may_start(1000.0, 871.0, [done, None])
    assert not _may_start(1000.0, 0.0, [done | {"status": "stopped"}, None])
    assert _may_start(float("inf"), 0.0, [done, None])


def test_an_interrupt_keeps_only_chunks_that_are_in_the_metrics(tmp_path, capsys, monkeypatch):
    """Ctrl-C after a chunk has trained but before its row is logged: the checkpoint saved at the
    interrupt is the last logged chunk's, so metrics.csv holds a row for every saved step."""
    from mjxrl import driver, train

    real, calls = driver._log, []

    def log_then_stop(*args, **kwargs):
        calls.append(kwargs["env_steps"])
        if len(calls) == 2:
            raise KeyboardInterrupt  # as a signal arriving between the chunk's end and its row
        return real(*args, **kwargs)

    monkeypatch.setattr(driver, "_log", log_then_stop)
    run_dir = tmp_path / "run"
    args = [a for a in COMMON if a not in ("seeds=2", "checkpoint_every=1")]
    args += ["algo.total_steps=160", "algo.num_chunks=4", "checkpoint_every=2"]
    assert train.main([*args, f"run_dir={run_dir}"]) == 130
    err = capsys.readouterr().err
    assert "saved at 40 env steps" in err, err
    rows = [int(r["env_steps"]) for r in csv.DictReader((run_dir / "metrics.csv").open())]
    assert rows == [40] and _saved_steps(run_dir) == [40], (rows, _saved_steps(run_dir))
    monkeypatch.setattr(driver, "_log", real)
    assert train.main([*args, "resume=true", f"run_dir={run_dir}"]) == 0
    rows = [int(r["env_steps"]) for r in csv.DictReader((run_dir / "metrics.csv").open())]
    assert rows == [40, 80, 120, 160], rows
