"""Exported policies (ONNX through onnxruntime, npz through the NumPy runtime) act as the JAX policy."""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import onnxruntime as ort
import pytest

from mjxrl import config, export, exporter, runs
from mjxrl.numpy_policy import NumpyPolicy


def learner_state(overrides):
    cfg = config.load(overrides)
    env, learner = runs.build(cfg)
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    return env, learner, state


@pytest.mark.parametrize(
    "overrides",
    [
        ["env=omni_primitive", "algo=sac", "algo.num_envs=4", "algo.learning_starts=8", "algo.batch_size=4"],
        ["env=omni_primitive", "algo=td3", "algo.num_envs=4", "algo.learning_starts=8", "algo.batch_size=4"],
        ["env=omni_primitive", "algo=ppo", "algo.num_envs=4", "algo.unroll_length=2", "algo.num_minibatches=2"],
        ["env=panda", "algo=sac", "algo.num_envs=4", "algo.learning_starts=8", "algo.batch_size=4"],
    ],
    ids=["sac-omni", "td3-omni", "ppo-omni", "sac-panda"],
)
def test_onnx_and_numpy_agree_with_jax(overrides, tmp_path):
    env, learner, state = learner_state(overrides)  # fresh networks; the trained run below has real statistics
    fn = jax.jit(lambda obs: learner.policy(state, obs))
    files, error, scale = exporter.write(fn, env, "onnx", tmp_path)
    exporter.write(fn, env, "npz", tmp_path)
    assert error <= 1e-5 and files == ["policy.onnx"]
    obs = (np.random.default_rng(1).standard_normal((33, env.observation_size)) * 3.0).astype(np.float32)
    want = np.asarray(fn(jnp.asarray(obs)))
    session = ort.InferenceSession(str(tmp_path / "policy.onnx"), providers=["CPUExecutionProvider"])
    action, command = session.run(["action", "command"], {"obs": obs})
    np.testing.assert_allclose(action, want, atol=1e-5)
    # the command is the action in physical units: the same agreement, scaled (up to 5.4 rad/s an action of 1)
    np.testing.assert_allclose(command, want * np.asarray(scale)[None], rtol=1e-5, atol=1e-5 * float(np.max(scale)))
    numpy_policy = NumpyPolicy(tmp_path)
    np.testing.assert_allclose(numpy_policy(obs), want, atol=1e-5)
    np.testing.assert_allclose(numpy_policy(obs[:1]), want[:1], atol=1e-5)  # any batch size
    assert np.abs(want).max() <= 1.0


def test_export_cli_and_load_policy(tiny_omni_run, capsys):
    trained_run = tiny_omni_run
    assert export.main([f"run={trained_run}", "format=onnx"]) == 0
    assert export.main([f"run={trained_run}", "format=npz"]) == 0
    out = Path(trained_run) / "export"
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["env"] == "omni_primitive" and meta["algo"] == "ppo"
    assert meta["inputs"]["obs"]["shape"] == ["batch", 18] and meta["outputs"]["action"]["shape"] == ["batch", 3]
    assert "goal" in meta["observation_layout"]
    # one entry per format: the second export keeps the first's
    assert set(meta["formats"]) == {"onnx", "npz"}
    assert (out / "policy.onnx").is_file() and (out / "policy.npz").is_file()
    for entry in meta["formats"].values():
        assert entry["env_steps"] == 160 and entry["max_abs_difference_vs_jax"] <= 1e-5
    policy = runs.load_policy(trained_run)
    obs = np.random.default_rng(2).standard_normal((16, 18)).astype(np.float32)
    want = policy(obs)
    assert isinstance(want, np.ndarray) and want.shape == (16, 3)
    np.testing.assert_allclose(NumpyPolicy(out)(obs), want, atol=1e-5)
    session = ort.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
    np.testing.assert_allclose(session.run(["action"], {"obs": obs})[0], want, atol=1e-5)
    capsys.readouterr()
    for argv, message in [
        ([f"run={trained_run}", "format=tflite"], "format must be onnx or npz"),
        (["format=onnx"], "run=DIR is required"),
        ([f"run={trained_run / 'nothing'}"], "no config.yaml"),
        ([f"run={trained_run}", "colour=red"], "unknown key 'colour'"),
    ]:
        assert export.main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1
