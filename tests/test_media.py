"""Learning curves, the run report, evaluation videos and the primitive evaluation of a run."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mjxrl import curves, plot, policies, primitives, runs
from robots.omni import PRIMITIVES

ROOT = Path(__file__).resolve().parents[1]


def test_each_run_writes_curves_and_a_report(tiny_omni_run):
    run = Path(tiny_omni_run)
    assert (run / "learning_curves.png").stat().st_size > 10_000
    report = (run / "report.md").read_text()
    ev = json.loads((run / "train_eval.json").read_text())
    assert "# ppo on omni_primitive" in report and "learning_curves.png" in report
    assert f"| trained | 4 | {ev['policy']['success_rate']:.3f} | {ev['policy']['mean_return']:.3f} |" in report
    m = curves.read_metrics(run)
    assert m["env_steps"].tolist() == [80.0, 160.0] and np.isfinite(m["return"]).all()


def test_plot_compares_runs_with_a_band_over_seeds(tmp_path):
    for name, std in (("a", True), ("b", False)):
        (tmp_path / name).mkdir()
        head = "env_steps,wall_time,return,success_rate" + (",return_std,success_rate_std" if std else "")
        rows = [f"{s},{s / 100},{s / 1000},{s / 4000}" + (",0.5,0.1" if std else "") for s in (1000, 2000, 3000)]
        (tmp_path / name / "metrics.csv").write_text("\n".join([head, *rows]) + "\n")
    out = tmp_path / "cmp.png"
    assert plot.main([f"runs={tmp_path / 'a'},{tmp_path / 'b'}", f"out={out}", "labels=with seeds,one seed"]) == 0
    assert out.stat().st_size > 10_000
    assert curves.read_metrics(tmp_path / "a")["return_std"].tolist() == [0.5, 0.5, 0.5]
    assert plot.main([f"runs={tmp_path / 'missing'}"]) == 2
    assert plot.main([f"runs={tmp_path / 'a'}", "labels=x,y"]) == 2
    assert plot.main([str(tmp_path / "a")]) == 2  # every word is key=value
    # one run's figure goes into its own directory, not the current one
    assert plot.main([f"runs={tmp_path / 'b'}"]) == 0 and (tmp_path / "b" / "learning_curves.png").is_file()


def _evaluate_video(run_dir, env: dict, *words: str) -> subprocess.CompletedProcess:
    """`python -m mjxrl.evaluate run=DIR protocol.runs=5 video=true video_episodes=1 WORDS` under `env`."""
    argv = [sys.executable, "-m", "mjxrl.evaluate", f"run={run_dir}", "protocol.runs=5", "video=true"]
    argv.append("video_episodes=1")
    return subprocess.run([*argv, *words], capture_output=True, text=True, cwd=ROOT, env=env)


def test_primitive_evaluation_bundle_and_video(tiny_omni_run, tmp_path):
    out = _evaluate_video(tiny_omni_run, dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL") or "egl"))
    if out.returncode == 2 and "could not render" in out.stderr:
        pytest.skip("no OpenGL backend for the renderer here: " + out.stderr.strip())
    assert out.returncode == 0, out.stderr
    result = json.loads((Path(tiny_omni_run) / "evaluation.json").read_text())
    assert list(result["primitives"]) == list(PRIMITIVES) and result["runs"] == 5
    for r in result["primitives"].values():
        assert r["runs"] == 5 and 0 <= r["successes"] <= 5 and r["dist_err_cm"] >= 0
    assert Path(result["videos"][0]).stat().st_size > 10_000
    assert "Movement primitives" in (Path(tiny_omni_run) / "report.md").read_text()
    # the policy bundle acts as the run's policy and loads from a library by name
    policies.save(tiny_omni_run, tmp_path / "lib" / "no_payload")
    lib = primitives.load("no_payload", root=tmp_path / "lib")
    obs = np.random.default_rng(0).standard_normal((4, 18)).astype(np.float32)
    np.testing.assert_allclose(np.asarray(lib.act(obs)), runs.load_policy(tiny_omni_run)(obs), atol=1e-6)
    assert lib.index("left_25cm") == 7
    with pytest.raises(Exception, match="no primitive policies"):
        primitives.load("heavy", root=tmp_path / "lib")


def test_video_without_a_renderer_is_refused_before_the_evaluation(tiny_omni_run, tmp_path):
    """video=true where no renderer can be made (GLFW with no display): one line before any work, no
    evaluation written (it used to fail only after the whole evaluation, keeping nothing)."""
    env_vars = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env_vars["MUJOCO_GL"] = "glfw"
    before = sorted(p.name for p in Path(tiny_omni_run).iterdir())
    out = _evaluate_video(tiny_omni_run, env_vars, f"out={tmp_path / 'x.json'}")
    if out.returncode == 0:
        pytest.skip("GLFW renders here without a display")
    lines = [x for x in out.stderr.strip().splitlines() if x.strip()]
    assert out.returncode == 2 and lines[-1].startswith("error: video=true could not render ("), out.stderr
    assert not any(x.startswith("evaluating ") for x in lines), lines  # refused before the work
    assert sorted(p.name for p in Path(tiny_omni_run).iterdir()) == before and not (tmp_path / "x.json").exists()
