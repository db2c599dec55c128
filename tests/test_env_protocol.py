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
from envs.base import Marker, Protocol, Task, check_sizes
from mjxrl import config, driver, evaluate, reproduce, tables
from mjxrl.registry import ENVS, REPORTS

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


@dataclasses.dataclass(frozen=True)
class PuckSizes:
    goals: int = 100  # episodes, each to a goal of its own
    slack: float = 1.0  # success within slack x the env's radius

    def __post_init__(self):
        check_sizes(self)


def _evaluate(env, act, sizes, seed, progress=None):
    if progress is not None:
        progress("puck episodes", 0, sizes.goals)
    final = episodes.evaluate(env, lambda obs, _: act(obs), jax.random.PRNGKey(seed), sizes.goals)
    if progress is not None:
        progress("puck episodes", sizes.goals, sizes.goals)
    reached = np.asarray(final["distance"]) < sizes.slack * env.config.radius
    return {
        "episodes": sizes.goals,
        "reached": float(np.mean(reached | (np.asarray(final["success"]) > 0))),
        "distance": float(np.mean(final["distance"])),
    }


def _starts(env, sizes, seed, k):
    return jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(seed), k))


PUCK = Protocol(
    "puck",
    PuckSizes,
    _evaluate,
    _starts,
    stages=lambda config, sizes: [("puck episodes", sizes.goals)],
    priors={"puck episodes": (5.0, 0.001)},
    work=lambda config, sizes: f"{sizes.goals} puck goals of {config.max_steps} steps",
    summary=lambda result: f"reached {result['reached']:.3f}",
)
PUCK_REPORT = tables.Report(
    lambda r: ["# Puck", "", f"{r['episodes']} goals: reached {r['reached']:.3f}, {r['distance']:.3f} m left"],
    figures=("reached", "distance"),
    shown=("reached",),
)


@pytest.fixture(scope="module")
def puck_run(tmp_path_factory):
    if "puck" not in ENVS.names():  # the registration: the env with its protocol, the protocol's report
        ENVS.register("puck", PuckConfig, PuckReach, evaluation=PUCK)
        REPORTS.register(PUCK, PUCK_REPORT)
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
    code = evaluate.main(
        [f"run={puck_run}", "protocol.goals=16", "protocol.slack=1.5", "video=true", "video_episodes=1"]
    )
    out, err = capsys.readouterr()
    if code == 2 and "could not render" in err:
        pytest.skip("no OpenGL backend for the renderer here: " + err.strip())
    assert code == 0, err
    assert "16 puck goals of 20 steps" in err and "puck episodes: 16/16" in err, err
    result = json.loads((puck_run / "evaluation.json").read_text())
    assert result["protocol"] == "puck" and result["episodes"] == 16 and 0.0 <= result["reached"] <= 1.0
    assert f"reached {result['reached']:.3f}" in out, out
    assert result["videos"] and (puck_run / "videos" / "episode_0.gif").stat().st_size > 5_000
    assert "16 goals: reached" in (puck_run / "evaluation.md").read_text()


def test_its_protocol_keys_are_its_own_in_help_errors_and_tables(puck_run, tmp_path, capsys):
    """The protocol's sizes are `evaluate`'s `protocol.*` section and a table's `protocol:` mapping; a
    smoke table of the env keeps and shows the figures its report names."""
    assert evaluate.main(["--help"]) == 0
    assert "protocol.goals=100" in capsys.readouterr().out
    assert evaluate.main([f"run={puck_run}", "protocol.n_configs=5", f"out={tmp_path / 'e.json'}"]) == 2
    assert "unknown key 'protocol.n_configs'; allowed: protocol.goals, protocol.slack" in capsys.readouterr().err
    table = tmp_path / "puck_table.yaml"
    table.write_text(
        """
envs: [puck]
algos: [ppo]
seeds: [0]
rows:
  short: [env.max_steps=10]
  long: [env.max_steps=20]
scales:
  smoke:
    train: [algo.num_envs=16, algo.unroll_length=10, algo.num_minibatches=2, algo.total_steps=1600,
            algo.num_chunks=1, eval_episodes=8]
    protocol: {goals: 8}
"""
    )
    words = [f"table={table}", "scale=smoke", f"runs={tmp_path / 'runs'}", f"out={tmp_path / 'out'}"]
    assert reproduce.main(words) == 0
    record = json.loads((tmp_path / "out" / "puck_table_smoke.json").read_text())
    assert [r["row"] for r in record["rows"]] == ["short", "long"]
    for r in record["rows"]:
        assert 0.0 <= r["reached"] <= 1.0 and r["distance"] > 0 and "rho_find" not in r
    cell = json.loads(next((tmp_path / "runs").rglob("evaluation.json")).read_text())
    assert cell["episodes"] == 8 and cell["protocol"] == "puck"
    assert "| reached | paper |" in (tmp_path / "out" / "puck_table_smoke.md").read_text()
    table.write_text(table.read_text().replace("goals: 8", "goals: 0"))
    assert reproduce.main(words) == 2
    assert "protocol.goals must be > 0" in capsys.readouterr().err
