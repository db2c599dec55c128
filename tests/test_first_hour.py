"""What a new user meets in the first hour: each surprise once found, and the behaviour that replaced it."""

import csv
import dataclasses
import json
import math
import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml

from agents import rollout
from envs.brax_env import BraxConfig, BraxEnv
from envs.omni.primitive import OmniPrimitive, PrimitiveConfig
from envs.panda.reach import PandaReach, ReachConfig
from mjxrl import (
    cli,
    config,
    curves,
    driver,
    evaluate,
    evaluation,
    logger,
    navigate,
    navigation,
    plan,
    plot,
    progress,
    runs,
    train,
)
from planners import grid_vi, maps
from robots import omni

ROOT = Path(__file__).resolve().parents[1]


def _one_line_error(capsys, expected: str) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and expected in err, err
    return err


# 1. resume=true checks the saved configuration before restoring anything ----------------------


@pytest.mark.parametrize(
    "change, key",
    [
        (["algo.num_envs=16"], "algo.num_envs=8, not 16"),
        (["algo=sac"], "algo.name='ppo', not 'sac'"),
        (["env=panda", "algo=ppo"], "env.name='omni_primitive', not 'panda'"),
    ],
)
def test_resume_with_another_config_names_the_key(tiny_omni_run, tiny_omni_overrides, change, key, capsys):
    base = (
        tiny_omni_overrides if change[0].startswith("algo.") else ["eval_episodes=4", "env=omni_primitive", "algo=ppo"]
    )
    argv = [a for a in base if a.split("=")[0] not in {c.split("=")[0] for c in change}] + change
    assert train.main([*argv, "resume=true", f"run_dir={tiny_omni_run}"]) == 2
    err = _one_line_error(capsys, key)
    assert "cannot resume" in err and "Traceback" not in err


def test_a_new_run_refuses_a_directory_holding_a_run_and_writes_nothing(tmp_path, tiny_omni_overrides, capsys):
    """A copy of a finished run without its checkpoints (a results folder, say) is not overwritten."""
    used = tmp_path / "results"
    used.mkdir()
    files = {"config.yaml": "seed: 0\n", "metrics.csv": "env_steps\n16\n", "train_eval.json": "{}\n"}
    for name, text in files.items():
        (used / name).write_text(text)
    assert train.main([*tiny_omni_overrides, f"run_dir={used}"]) == 2
    _one_line_error(capsys, "already holds a run's files (config.yaml, metrics.csv, train_eval.json)")
    assert {p.name: p.read_text() for p in used.iterdir()} == files
    for alone in ("report.md", "learning_curves.png", "evaluation.md"):  # any one file a run writes
        kept = tmp_path / alone.replace(".", "_")
        kept.mkdir()
        (kept / alone).write_text("mine\n")
        assert train.main([*tiny_omni_overrides, f"run_dir={kept}"]) == 2
        _one_line_error(capsys, f"already holds a run's files ({alone})")
        assert [p.name for p in kept.iterdir()] == [alone] and (kept / alone).read_text() == "mine\n"


def test_resume_without_checkpoints_refuses_a_used_directory(tmp_path, tiny_omni_overrides, capsys):
    used = tmp_path / "typo"
    used.mkdir()
    (used / "notes.txt").write_text("not a run\n")
    assert train.main([*tiny_omni_overrides, "resume=true", f"run_dir={used}"]) == 2
    _one_line_error(capsys, "holds no checkpoint to resume from")
    assert not (used / "checkpoints").exists() and not (used / "config.yaml").exists()
    # an empty directory is where a first run of a resumable job starts
    (tmp_path / "new").mkdir()
    fresh = config.load([*tiny_omni_overrides, "resume=true", f"run_dir={tmp_path / 'new'}"])
    runs.check_start(fresh)


def test_resume_where_no_directory_is_names_the_runs_near_it(tmp_path, tiny_omni_overrides, capsys):
    """A mistyped run directory with resume=true (it used to train a fresh run there without a word):
    one line naming the run directories near it; a table's cells (`start_missing`) start there."""
    for name in ("10-30-00", "10-45-12"):
        (tmp_path / "2026-12-21" / name).mkdir(parents=True)
        (tmp_path / "2026-12-21" / name / "config.yaml").write_text("seed: 0\n")
    typo = tmp_path / "2026-12-21" / "10-30-01"
    assert train.main([*tiny_omni_overrides, "resume=true", f"run_dir={typo}"]) == 2
    err = _one_line_error(capsys, f"resume=true but {typo} does not exist, so there is nothing to resume")
    assert f"near it: {tmp_path / '2026-12-21' / '10-30-00'}, " in err, err
    assert not typo.exists()
    runs.check_start(config.load([*tiny_omni_overrides, "resume=true", f"run_dir={typo}"]), start_missing=True)


# 2. what the README's first commands promise is installed by them --------------------------------


def test_the_plain_install_brings_what_every_command_uses():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    names = {re.split(r"[<>=\[ ]", d)[0].lower() for d in deps}
    # learning curves and reports (every run), ONNX export, videos and navigation plots, TMP-RL
    assert {"matplotlib", "pillow", "onnx", "onnxruntime", "clingo"} <= names
    assert "chex" not in names


def test_a_missing_optional_package_is_one_line_naming_the_extra():
    if __import__("importlib").util.find_spec("ompl") is not None:
        pytest.skip("OMPL is installed here")
    out = subprocess.run(
        [sys.executable, "benchmarks/planners_vs_ompl.py", "--n", "2", "--n-ompl", "1"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert out.returncode == 2 and out.stderr.strip().count("\n") == 0, out.stderr
    assert "pip install -e '.[bench]'" in out.stderr


# 3. a navigation that ends in a collision shows where ---------------------------------------------


def test_a_collision_is_drawn_where_it_happened(tmp_path):
    m = maps.load(ROOT / "envs" / "omni" / "maps" / "lab.txt")
    env = OmniPrimitive(PrimitiveConfig(ctrl_dt=0.5, max_steps=4))

    def swerve(obs):  # drives sideways whatever the primitive asks: into the map's edge
        return jnp.broadcast_to(jnp.array([1.0, -1.0, 0.0]), (obs.shape[0], 3))

    starts, goals = np.array([[0, 17]]), np.array([[8, 0]])
    hidden = np.zeros((1, *m.occupied.shape), bool)
    res = navigation.navigate(
        m, swerve, env, starts, goals, hidden, grid_vi.GridConfig(), sensing=1.25, max_primitives=10
    )
    run = res["per_run"][0]
    assert run["outcome"] == "collision" and run["time_to_goal_s"] is None
    driven = curves.driven_poses(run)
    assert len(driven) == run["collision_at"] + 1 <= len(run["poses"])
    h, w = m.occupied.shape
    cells = [maps.world_to_cell(m, (x, y)) for x, y, _ in driven]
    inside = np.array([0 <= r < h and 0 <= c < w for r, c in cells])
    touch = maps.disc_hits(m, m.occupied, driven[:, :2], omni.BASE_RADIUS)  # the footprint (tests/test_footprint.py)
    assert not inside[-1] or touch[-1], "the drawn path ends in the collision"
    assert inside[:-1].all() and not touch[:-1].any(), "and is free before it"
    curves.navigation(m, run, tmp_path / "nav.png")
    assert (tmp_path / "nav.png").stat().st_size > 10_000


# 4. the minimum budget is said right, and 1e5 is an integer ---------------------------------------


def test_the_minimum_budget_hint_is_the_real_minimum(capsys):
    assert train.main(["algo.total_steps=100"]) == 2
    err = _one_line_error(capsys, "need algo.total_steps >= ")
    needed = int(re.search(r">= (\d+)", err).group(1))
    # the quick preset's 128 envs: learning_starts rounded up to whole steps of all envs, then one more
    assert needed == -(-2_000 // 128) * 128 + 128
    assert train.main(["preset=thesis", "algo.total_steps=100"]) == 2
    assert int(re.search(r">= (\d+)", _one_line_error(capsys, "need algo.total_steps >= ")).group(1)) == 2_000 + 16
    runs.build(config.load([f"algo.total_steps={needed}"]))  # enough
    assert train.main([f"algo.total_steps={needed - 1}"]) == 2
    _one_line_error(capsys, f">= {needed}")
    assert config.load(["algo.total_steps=1e5"]).algo.total_steps == 100_000
    assert cli.convert("100_000", int, "k") == 100_000
    with pytest.raises(cli.UsageError, match="must be an integer"):
        cli.convert("1.25", int, "algo.total_steps")


def test_the_quick_preset_is_the_default_and_the_thesis_settings_one_key_away(tmp_path):
    """`preset=quick` (the default) puts the registry's words before the user's: progress shaping, a
    stop on success and 128 envs for SAC on the Panda; any key given wins; `preset=thesis` gives the
    dataclasses' defaults (the thesis'), which the paper tables use."""
    from agents import sac
    from envs.panda.reach import ReachConfig
    from mjxrl import reproduction

    quick = config.load(["env=panda", "algo=sac"])
    assert (quick.run.preset, quick.env.shaping, quick.run.stop_success) == ("quick", 10, 0.99)
    assert quick.algo.num_envs == 128
    mine = config.load(["env.shaping=2", "stop_success=none", "algo.num_envs=8"])
    assert (mine.env.shaping, mine.run.stop_success, mine.algo.num_envs) == (2, None, 8)
    thesis = config.load(["preset=thesis", "env=panda", "algo=sac"])
    assert thesis.env == ReachConfig() and thesis.algo == sac.SACConfig() and thesis.run.stop_success is None
    assert config.load(["algo=ppo"]).algo.num_envs == config.load(["algo=ppo", "preset=thesis"]).algo.num_envs
    with pytest.raises(cli.UsageError, match="preset must be one of quick, thesis, got 'fast'"):
        config.load(["preset=fast"])
    table = reproduction.load_table("safety")
    for cell in reproduction.cells(table, "safety", "cpu", tmp_path):
        assert cell.cfg.run.preset == "thesis" and cell.cfg.run.stop_success is None
        assert cell.cfg.env.shaping == (10.0 if cell.row == "ours" else 0.0)


# 5. long work says what it is doing, with a rate and the time left --------------------------------


def test_progress_says_compiling_then_a_rate_and_an_eta_in_80_columns(capsys):
    display = driver.Display(199_760)
    display.stage("compiling")
    row = {"env_steps": 9_988, "steps_per_second": 12_345.6, "return": -3.21, "success_rate": 0.5}
    display.update(row, 123.4)
    display.update({**row, "env_steps": 19_976, "return": float("nan")}, 61.0)
    display.close()
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "compiling ..."
    assert lines[1] == "steps 10k/200k 12,346/s ret -3.21 succ 0.50 ETA 0:02:03"
    assert lines[2].endswith("ret - succ 0.50 ETA 0:01:01")
    assert max(len(line) for line in lines) <= 80


def test_stage_lines_move_while_a_batch_runs_and_say_when_they_run_past_the_estimate(capsys):
    """A batch of 0.5 s under a beat of 0.1 s: lines while it runs, the time left from the estimate of
    0.3 s, then "longer than estimated" once the batch outlasts it (never a fixed "about 1 s left"),
    then from the batches after the first; the stage's size and seconds kept for the rates."""
    p = progress.Progress({"prm planning": 0.3}, every=0.1)
    p("prm planning", 0, 6)
    time.sleep(0.55)
    p("prm planning", 2, 6)
    time.sleep(0.3)
    p("prm planning", 4, 6)
    time.sleep(0.35)
    p("prm planning", 6, 6)
    p.close()
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) >= 8, lines
    assert all(line.startswith("  prm planning: ") for line in lines)
    assert lines[-1].endswith("done)") and sum("done" in line for line in lines) == 1
    assert all(("left" in line or "longer than estimated" in line) and " 0 s left" not in line for line in lines[:-1])
    first = [line for line in lines if line.startswith("  prm planning: 0/6 ")]
    assert len(first) >= 4, lines  # the first batch's beats
    assert first[-1].endswith("longer than estimated; no batch finished yet to estimate from)"), first
    assert not any("about 1 s left" in line for line in first), first
    units, seconds = p.finished["prm planning"]
    assert units == 6 and 1.1 <= seconds < 3.0


def test_rates_fit_a_line_through_the_sizes_seen_and_start_from_the_cpus(tmp_path):
    rates, priors = progress.Rates(tmp_path / "rates.json"), evaluation.priors("panda")  # protocol's, planners'
    total, each, source = rates.estimate([("prm planning", 500), ("rho_find episodes", 5000)], priors)
    fixed, per = progress.PLANNING_PRIORS["prm planning"]
    assert each["rho_find episodes"] == pytest.approx(sum(np.multiply(priors["rho_find episodes"], (1, 5000))))
    assert source == "a 2-core CPU's rates" and each["prm planning"] == pytest.approx(fixed + 500 * per)
    assert total == pytest.approx(sum(each.values()))
    rates.record({"x": (10, 12.0)})
    rates.record({"x": (100, 30.0)})  # fixed 10 s, 0.2 s a unit
    total, each, source = rates.estimate([("x", 1000)])
    assert total == pytest.approx(210.0) and source == "the last runs on this machine"
    assert rates.estimate([("x", 10), ("never seen", 3)])[0] is None  # a stage without a rate: no total
    (tmp_path / "rates.json").write_text("{not json")
    assert rates.estimate([("prm planning", 500)])[0] == pytest.approx(fixed + 500 * per)


def test_small_evaluations_do_not_throw_the_default_evaluations_forecast(tmp_path):
    """The stages kept by two small `evaluate` runs on this 2-core CPU (4 and 8 configurations: their
    seconds mostly compilation, PRM's second faster than its first with a warm cache) are too small to
    tell the seconds of 500: the default evaluation's forecast stays within a factor of 2 of the one
    from the rates of a default evaluation on a 2-core CPU (a line through those two runs said 82 min)."""
    small = {
        "prm planning": [[4, 39.078], [8, 19.304]],
        "rho_collide episodes": [[4, 0.566], [8, 0.449]],
        "rho_find episodes": [[8, 29.692], [16, 32.556]],
        "rrt planning": [[4, 32.47], [8, 29.985]],
    }
    (tmp_path / "rates.json").write_text(json.dumps({progress.device_kind(): small}))
    default = evaluation.stages(evaluation.Settings(), "panda")
    assert dict(default) == {
        "rho_find episodes": 5000,
        "rho_collide episodes": 1000,
        "rrt planning": 500,
        "prm planning": 500,
    }
    priors = evaluation.priors("panda")
    total = progress.Rates(tmp_path / "rates.json").estimate(default, priors)[0]
    prior = progress.Rates(tmp_path / "none.json").estimate(default, priors)[0]
    assert prior / 2 <= total <= prior * 2, (total, prior)
    fits = {stage: progress._line(runs, None) for stage, runs in small.items()}  # the old forecast
    assert sum(f[0] + f[1] * dict(default)[stage] for stage, f in fits.items()) > 60 * 60


def test_evaluate_reports_its_stages_and_counts_the_planners_in_its_time(tiny_panda_run, capsys):
    out = tiny_panda_run / "eval" / "first.json"
    args = ["protocol.n_configs=6", "protocol.repeats=2", "protocol.safety_configs=6", "protocol.batch=8"]
    args += ["seed_index=0", "planners=rrt,prm"]
    args += ["planner.nodes=128", "planner.roadmap_nodes=64", "planner.radius=3.0", "planner.max_iters=200"]
    args += ["planner.shortcut_tries=8", "planner.ik_seeds=8", "planner.goals=2", "planner.path_capacity=32"]
    assert evaluate.main([f"run={tiny_panda_run}", *args, f"out={out}"]) == 0
    err = capsys.readouterr().err
    assert re.search(
        r"in batches of 8, rrt, prm on the 6 configurations \(smoothness\); about [\d.]+ (s|min) \(",
        " ".join(err.split()),
    ), err
    for stage in ("rho_find episodes: 8/12", "rho_find episodes: 12/12", "rho_collide episodes: 6/6"):
        assert stage in err, err
    assert "rrt planning: 6/6" in err and "prm planning: 6/6" in err, err
    result = json.loads(out.read_text())
    assert result["seconds"] >= result["smoothness"]["seconds"] > 0
    # the protocol's figures, consistent with its own per-configuration record
    assert result["env_steps"] == 64 and result["n_configs"] == 6 and result["repeats"] == 2
    assert result["rho_find"] == pytest.approx(np.mean(result["per_config"]["success_rate"]))
    assert 0.0 <= result["rho_find"] <= 1.0 and result["rho_collide"] >= 0.0
    assert "| SAC | panda |" in out.with_suffix(".md").read_text()
    # smoothness (thesis eq. 4.5): recomputed from the per-configuration record
    sm, per = result["smoothness"], result["per_config"]
    model, rrt, prm = (np.array([np.nan if x is None else x for x in per[k]]) for k in ("mean_jd", "rrt_jd", "prm_jd"))
    both = np.isfinite(model) & np.isfinite(rrt) & np.isfinite(prm)
    assert sm["configs_compared"] == both.sum()
    if both.any():
        assert sm["rho_joint"] == pytest.approx(np.mean((rrt[both] / model[both] + prm[both] / model[both]) / 2))
    else:
        assert sm["rho_joint"] is None
    assert sm["planner_success"]["rrt"] > 0 and sm["planner_success"]["prm"] > 0
    assert "rho_cartesian" in out.with_suffix(".md").read_text()
    # 7. a second evaluation does not silently replace the first
    assert evaluate.main([f"run={tiny_panda_run}", *args, f"out={out}"]) == 2
    _one_line_error(capsys, "exists already; pass overwrite=true")
    again = [a for a in args if not a.startswith("planners=")] + ["planners=none", "overwrite=true"]
    assert evaluate.main([f"run={tiny_panda_run}", *again, f"out={out}"]) == 0
    assert "smoothness" not in json.loads(out.read_text())


# 6. a chunk in which no episode ended logs nothing, not zero --------------------------------------


def test_a_chunk_without_finished_episodes_logs_a_gap(tmp_path):
    metrics = {"episodes": jnp.zeros(5), "episode": {"return": jnp.zeros(5), "success": jnp.zeros(5)}, "q": jnp.ones(5)}
    summary = rollout.summarise(metrics)
    assert math.isnan(float(summary["episode"]["return"])) and float(summary["q"]) == 1.0
    row = {"env_steps": 10, "wall_time": 1.0, "steps_per_second": 5.0, **driver.row(summary, 1)}
    assert math.isnan(row["return"]) and math.isnan(row["success_rate"])
    log = logger.RunLogger(tmp_path / "metrics.csv", tmp_path / "tb")
    log.log(row)
    log.log({**row, "env_steps": 20, "return": -1.5, "success_rate": 0.25})
    log.close()
    rows = list(csv.DictReader((tmp_path / "metrics.csv").open()))
    assert rows[0]["return"] == "" and rows[1]["return"] == "-1.5"
    read = curves.read_metrics(tmp_path)
    assert math.isnan(read["return"][0]) and read["return"][1] == -1.5


# 7. the rest: an unreachable goal, examples that work, nothing suggested that is not there ---------


def test_plan_grid_with_an_unreachable_goal_says_so_and_exits_1(tmp_path, capsys):
    closed = tmp_path / "closed.txt"
    closed.write_text("#####\n#S..#\n#####\n#..G#\n#####\n")
    assert plan.main(["grid", f"map={closed}"]) == 1
    captured = capsys.readouterr()
    assert "cannot be reached" in captured.err and len(captured.err.strip().splitlines()) == 1
    record = json.loads(captured.out.strip().splitlines()[-1])
    assert record["reached"] is False and record["path"] == [[1, 1]] and record["primitives"] == []


def test_every_example_in_plan_help_parses(capsys):
    assert plan.main(["--help"]) == 0
    text = capsys.readouterr().out
    examples = re.findall(r"python -m mjxrl\.plan (panda|grid) ([^\n`]*)", text)
    assert len([e for e in examples if e[1].strip() and "key=value" not in e[1]]) >= 3
    for family, words in examples:
        if "key=value" in words:
            continue
        spec, sections = (
            (plan.PandaArgs, {"planner": plan.PlannerConfig()})
            if family == "panda"
            else (plan.GridArgs, {"grid": grid_vi.GridConfig()})
        )
        cli.parse(spec, words.split(), sections)  # raises on a key that is not this family's


def test_the_readmes_python_snippet_evaluates_a_run_and_plans_a_batch(tiny_panda_run, capsys):
    """The README's "In Python" code, as written, on a run of the suite: the library prints nothing
    of its own, the figures are the evaluation's and the planners' (fractions, a path from the start)."""
    readme = (ROOT / "README.md").read_text()
    code = re.search(r"### In Python\n.*?```python\n(.*?)```", readme, re.S).group(1)
    assert '"outputs/DATE/TIME"' in code
    exec(compile(code.replace('"outputs/DATE/TIME"', repr(str(tiny_panda_run))), "README.md", "exec"), {})
    out, err = capsys.readouterr()
    evaluated, planned = [line.split(" ", 2) for line in out.strip().splitlines()]
    assert all(0.0 <= float(x) <= 1.0 for x in evaluated[:2]) and err == ""
    assert 0.0 <= float(planned[0]) <= 1.0 and planned[1].startswith("[[")


def test_no_command_the_docs_suggest_is_missing():
    readme = (ROOT / "README.md").read_text()
    for line in readme.splitlines():
        if "tensorboard --logdir" in line:
            assert "pip install tensorboard" in readme, "TensorBoard is not a dependency: say how to get it"


# 8. the logged return is each episode's own, after auto-resets, for every env ---------------------


def _envs():
    return {
        "panda": PandaReach(ReachConfig(max_steps=5, collision_ends=False)),
        "omni_primitive": OmniPrimitive(PrimitiveConfig(ctrl_dt=0.1, max_steps=3)),
        "brax": BraxEnv(BraxConfig(env_name="inverted_pendulum", episode_length=7)),
    }


@pytest.mark.parametrize("name", ["panda", "omni_primitive", "brax"])
def test_the_logged_return_is_the_episode_return_after_auto_resets(name):
    env = _envs()[name]
    n, steps = 4, 3 * env.episode_length + 2

    def body(state, key):
        key_act, key_reset = jax.random.split(key)
        action = jax.random.uniform(key_act, (n, env.action_size), minval=-1.0, maxval=1.0)
        state, transition = rollout.step(env, state, action, key_reset)
        return state, (transition.reward, transition.done, state.metrics["return"], rollout.episode_sums(env, state))

    state = rollout.reset(env, jax.random.PRNGKey(0), n)
    _, (reward, done, logged, sums) = jax.jit(
        lambda s: jax.lax.scan(body, s, jax.random.split(jax.random.PRNGKey(1), steps))
    )(state)
    reward, done, logged = np.asarray(reward), np.asarray(done) > 0, np.asarray(logged)
    running, finished = np.zeros(n), []
    for t in range(steps):
        running += reward[t]
        for i in np.nonzero(done[t])[0]:
            assert logged[t, i] == pytest.approx(running[i], rel=1e-5, abs=1e-5), (name, t, i)
            finished.append(running[i])
            running[i] = 0.0
    assert len(finished) >= n * 2, "episodes ended and restarted"
    assert float(np.sum(np.asarray(sums["episode"]["return"]))) == pytest.approx(sum(finished), rel=1e-4, abs=1e-4)
    assert float(np.sum(np.asarray(sums["episodes"]))) == len(finished)


def test_every_command_has_help_listing_its_keys_with_defaults(capsys):
    from mjxrl import export

    for main, keys in (
        (train.main, ["seed=0", "algo.total_steps=200000", "env.max_speed=0.2", "run_dir="]),
        (evaluate.main, ["run=DIR", "protocol.n_configs=500", "protocol.runs=100", "planner.nodes=1024"]),
        (export.main, ["format=onnx", "seed_index=0"]),
        (plan.main, ["planner=rrtc", "map=FILE", "grid.discount=0.95"]),
        (navigate.main, ["variant=no_payload", "sensing=1.5", "radius=0.185", "payload=none", "grid.slip=0.0"]),
        (plot.main, ["runs=DIR[,DIR...]", "labels=none"]),
    ):
        assert main(["--help"]) == 0
        text = capsys.readouterr().out
        for key in keys:
            assert key in text, (main.__module__, key)


def test_multirun_sweeps_every_combination(tmp_path, tiny_omni_overrides, capsys):
    assert config.expand(["algo=sac,td3", "seed=0,1"]) == [
        ["algo=sac", "seed=0"],
        ["algo=sac", "seed=1"],
        ["algo=td3", "seed=0"],
        ["algo=td3", "seed=1"],
    ]
    sweep = tmp_path / "sweep"
    assert train.main(["-m", *tiny_omni_overrides, "seed=3,4", f"run_dir={sweep}"]) == 0
    jobs = yaml.safe_load((sweep / "multirun.yaml").read_text())
    assert [j[-1] for j in jobs.values()] == ["seed=3", "seed=4"]
    for i, seed in enumerate((3, 4)):
        saved = yaml.safe_load((sweep / str(i) / "config.yaml").read_text())
        assert saved["seed"] == seed and (sweep / str(i) / "train_eval.json").is_file()
    a, b = (json.loads((sweep / str(i) / "train_eval.json").read_text()) for i in (0, 1))
    assert a["policy"] != b["policy"] or a["random_policy"] == b["random_policy"]
    # every job is checked before the first one starts
    capsys.readouterr()
    assert train.main(["-m", *tiny_omni_overrides, "seed=5,x", f"run_dir={tmp_path / 'bad'}"]) == 2
    _one_line_error(capsys, "seed must be an integer")
    assert not (tmp_path / "bad").exists()


def test_args_dataclasses_reject_what_they_must(capsys):
    assert dataclasses.is_dataclass(evaluate.EvaluateArgs)
    assert evaluate.main(["run=/nonexistent"]) == 2
    _one_line_error(capsys, "holds no config.yaml")
    assert evaluate.main(["run=x", "planners=astar"]) == 2
    _one_line_error(capsys, "planners must be 'none' or some of rrt, rrtc, prm, lazyprm")
    assert evaluate.main(["run=x", "plan_memory_gb=0"]) == 2
    _one_line_error(capsys, "plan_memory_gb must be > 0 (GB), got 0.0")
    assert plan.main(["panda", "memory_gb=-1"]) == 2
    _one_line_error(capsys, "memory_gb must be > 0 (GB), got -1.0")


@pytest.mark.parametrize("again", [[], ["resume=true"]])
def test_a_run_stopped_while_it_compiles_is_taken_up_again_by_the_same_command(
    tmp_path, tiny_omni_overrides, capsys, monkeypatch, again
):
    """Ctrl-C before the first checkpoint (at `Program.prepare`: compiling) leaves only what a run
    writes first; the same command, or with resume=true, trains the run from the start."""
    from mjxrl import program

    def interrupted(self, iterations):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(program.Program, "prepare", interrupted)
        run_dir = tmp_path / "run"
        assert train.main([*tiny_omni_overrides, f"run_dir={run_dir}"]) == 130
    left = {p.name for p in run_dir.iterdir()}
    assert left and left <= set(runs.START_FILES) and not runs.checkpoint_steps(run_dir / "checkpoints"), left
    capsys.readouterr()
    assert train.main([*tiny_omni_overrides, f"run_dir={run_dir}", *again]) == 0
    assert runs.checkpoint_steps(run_dir / "checkpoints")[-1] == 160
    assert json.loads((run_dir / "train_eval.json").read_text())["env_steps"] == 160


def test_ctrl_c_keeps_the_last_chunk_says_how_to_go_on_and_exits_130(
    tmp_path, tiny_omni_overrides, capsys, monkeypatch
):
    """Ctrl-C arrives while the second chunk trains (simulated at `Program.train`; the handling is the
    command's own): the first chunk's state is saved though no checkpoint was due, one line says so with
    the exact command that continues, and that command ends the run."""
    from mjxrl import program

    real, calls = program.Program.train, []

    def interrupted_second_chunk(self, state, iterations):
        calls.append(iterations)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(self, state, iterations)

    monkeypatch.setattr(program.Program, "train", interrupted_second_chunk)
    run_dir = tmp_path / "run"
    assert train.main([*tiny_omni_overrides, f"run_dir={run_dir}"]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert "Traceback" not in "\n".join(err) and err[-1].startswith("interrupted: saved at 80 env steps in "), err
    assert runs.checkpoint_steps(run_dir / "checkpoints") == [80]
    monkeypatch.undo()
    command = err[-1].split("continue with: python -m mjxrl.train ", 1)[1].split()
    assert command[-2:] == [f"run_dir={run_dir}", "resume=true"]
    assert train.main(command) == 0
    rows = list(csv.DictReader((run_dir / "metrics.csv").open()))
    assert [int(r["env_steps"]) for r in rows] == [80, 160]
    assert json.loads((run_dir / "train_eval.json").read_text())["env_steps"] == 160


def test_a_stage_past_its_estimate_is_re_estimated_from_its_own_rate(monkeypatch):
    """By a clock set by hand: the forecast said 10 s; at 5 s, 5 s left; at 30 s with nothing done, past
    it; the first batch (100 of 400) ending at 30 s, 90 s more at the stage's rate (30 s / 100 x 300);
    the next batches' rate after that (10 s for 100: 20 s for the last 200)."""
    clock = {"now": 1000.0}
    monkeypatch.setattr(progress.time, "perf_counter", lambda: clock["now"])
    p = progress.Progress({"rrt planning": 10.0}, every=1e9)
    p("rrt planning", 0, 400)
    clock["now"] = 1005.0
    assert p._said(clock["now"]) == "about 5 s left"
    clock["now"] = 1030.0
    assert p._said(clock["now"]) == "longer than estimated; no batch finished yet to estimate from"
    p("rrt planning", 100, 400)
    assert p._said(clock["now"]) == "longer than estimated; about 1.5 min left at its rate so far"
    clock["now"] = 1040.0
    p("rrt planning", 200, 400)
    assert p._said(clock["now"]) == "about 20 s left"
    p.close()
