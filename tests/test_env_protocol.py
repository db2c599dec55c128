"""A new env is one file and one registration: this file's toy task trains, evaluates and renders
through the commands without a change anywhere else (envs/base.py is the protocol it follows)."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from brax.envs.base import State
from mujoco import mjx

from envs import episodes
from envs.base import Marker, Protocol, Task
from mjxrl import config, driver, evaluate
from mjxrl.registry import ENVS

TOY_XML = """
<mujoco model="puck">
  <option timestep="0.02"/>
  <worldbody>
    <light pos="0 0 3"/>
    <geom type="plane" size="1 1 0.1" rgba=".8 .8 .8 1" contype="0" conaffinity="0"/>
    <body name="puck" pos="0 0 0.05">
      <joint name="x" type="slide" axis="1 0 0" damping="0.5"/>
      <joint name="y" type="slide" axis="0 1 0" damping="0.5"/>
      <geom type="sphere" size="0.05" mass="1" rgba=".2 .4 .9 1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <velocity joint="x" kv="20"/>
    <velocity joint="y" kv="20"/>
  </actuator>
</mujoco>
"""


@dataclasses.dataclass(frozen=True)
class PuckConfig:
    max_steps: int = 20  # control steps of an episode
    radius: float = 0.08  # m: success within this distance of the goal


class PuckReach(Task):
    """A puck on a table driven by two velocity servos to a random goal. Observation [4]: goal - puck
    (m), puck velocity (m/s). Action [2]: velocity commands over 0.5 m/s."""

    episode_metrics = ("success", "distance")

    def __init__(self, config: PuckConfig = PuckConfig()):
        self.config = config
        self.mj_model = mujoco.MjModel.from_xml_string(TOY_XML)
        self.sys = mjx.put_model(self.mj_model)
        self._data0 = mjx.make_data(self.mj_model)

    observation_size = property(lambda self: 4)
    action_size = property(lambda self: 2)
    episode_length = property(lambda self: self.config.max_steps)

    def _obs(self, data, goal):
        return jnp.concatenate([goal - data.qpos, data.qvel]).astype(jnp.float32)

    def task_reset(self, rng):
        goal = jax.random.uniform(rng, (2,), minval=-0.4, maxval=0.4)
        data, zero = self._data0, jnp.zeros(())
        metrics = {"success": zero, "distance": jnp.linalg.norm(goal)}
        return State(data, self._obs(data, goal), zero, zero, metrics, {"goal": goal})

    def task_step(self, state, action):
        data = state.pipeline_state.replace(ctrl=jnp.clip(action, -1, 1) * 0.5)
        data = jax.lax.fori_loop(0, 5, lambda _, d: mjx.step(self.sys, d), data)
        distance = jnp.linalg.norm(state.info["goal"] - data.qpos)
        success = (distance < self.config.radius).astype(jnp.float32)
        metrics = {"success": success, "distance": distance}
        obs = self._obs(data, state.info["goal"])
        return state.replace(pipeline_state=data, obs=obs, reward=-distance + success, done=success, metrics=metrics)

    def markers(self, info):
        goal = jax.device_get(info["goal"])
        return [Marker("sphere", (self.config.radius, 0, 0), (0.1, 0.8, 0.2, 0.5), (goal[0], goal[1], 0.05))]


def _evaluate(env, act, settings, progress=None):
    final = episodes.evaluate(env, lambda obs, _: act(obs), jax.random.PRNGKey(settings.seed), settings.runs)
    return {
        "episodes": settings.runs,
        "reached": float(np.mean(final["success"])),
        "distance": float(np.mean(final["distance"])),
    }


def _starts(env, settings, k):
    return jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(settings.seed), k))


@pytest.fixture(scope="module")
def puck_run(tmp_path_factory):
    if "puck" not in ENVS.names():
        ENVS.register("puck", PuckConfig, PuckReach, evaluation=Protocol("puck", _evaluate, _starts))
    run_dir = tmp_path_factory.mktemp("puck")
    overrides = ["env=puck", "algo=ppo", "algo.num_envs=16", "algo.unroll_length=10", "algo.num_minibatches=2"]
    overrides += ["algo.total_steps=4800", "algo.num_chunks=3", "eval_episodes=32", f"run_dir={run_dir}"]
    driver.train([config.load(overrides)])
    return run_dir


def test_a_registered_env_trains_and_logs_its_own_episode_metrics(puck_run):
    header = (puck_run / "metrics.csv").read_text().splitlines()[0].split(",")
    assert {"return", "steps", "success_rate", "distance"} <= set(header)
    result = json.loads((puck_run / "train_eval.json").read_text())
    assert {"success_rate", "mean_distance", "mean_steps"} <= set(result["policy"])
    assert 0.0 < result["policy"]["mean_steps"] <= 20


def test_it_is_evaluated_by_its_own_protocol_and_rendered(puck_run, capsys):
    code = evaluate.main([f"run={puck_run}", "runs=16", "video=true", "video_episodes=1"])
    err = capsys.readouterr().err
    if code == 2 and "could not render" in err:
        pytest.skip("no OpenGL backend for the renderer here: " + err.strip())
    assert code == 0, err
    result = json.loads((puck_run / "evaluation.json").read_text())
    assert result["protocol"] == "puck" and result["episodes"] == 16 and 0.0 <= result["reached"] <= 1.0
    assert result["videos"] and (puck_run / "videos" / "episode_0.gif").stat().st_size > 5_000
    assert "| reached |" in (puck_run / "evaluation.md").read_text()
