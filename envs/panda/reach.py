"""Panda reach: bring the gripper within `distance_threshold` of a random target.

The task of panda-arm-rl-vs-planners-thesis (chapter 4): state s = (t, theta), an action is a vector
of joint velocities bounded by `max_speed` (a fraction of the Panda's velocity limits), an episode
ends at the target or after `max_steps`, and the reward is sparse: `-step_penalty` per step and the
boost f(p) on success, with f one of
  const:  c            joint:  c - JD(p)
  cartes: c - CD(p)    orient: c - OC(p)
(p the episode's path so far, c = `boost`).

Physics is MJX: each control step ramps the velocity servos from the previous command to the new one
over `ctrl_dt / sim_dt` physics steps. The command is clipped so that no joint can be carried past
its limit within one control period, which is why the model's limit constraints are disabled.
"""

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import Env, State
from mujoco import mjx

from envs.panda import MODEL_PATH
from mjxrl import metrics
from mjxrl.geometry import panda

REWARDS = ("const", "joint", "cartes", "orient")


@dataclasses.dataclass(frozen=True)
class ReachConfig:
    """Defaults of the reach task; hydra's `env.*` keys override them."""

    max_speed: float = 0.2  # fraction of the velocity limits (thesis: 0.1, 0.2, 1.0)
    max_steps: int = 50  # control steps per episode (thesis: 50, and 200 in the long runs)
    distance_threshold: float = 0.05  # m, success when |g - t| <= d
    reward: str = "joint"  # const | joint | cartes | orient
    boost: float = 10.0  # c of the boost functions
    step_penalty: float = 0.1  # reward is -step_penalty on every step short of the target
    reset_actions: int = 10  # p random actions applied after the home pose at reset
    target_range: float = 0.5  # rad; targets are the gripper at home + U(-r, r) per joint
    ctrl_dt: float = 0.05  # s per control step
    sim_dt: float = 0.01  # s per physics step

    def __post_init__(self):
        _check(0.0 < self.max_speed <= 1.0, "env.max_speed must be in (0, 1]", self.max_speed)
        _check(self.max_steps >= 1, "env.max_steps must be >= 1", self.max_steps)
        _check(self.distance_threshold > 0, "env.distance_threshold must be > 0", self.distance_threshold)
        _check(self.reward in REWARDS, f"env.reward must be one of {', '.join(REWARDS)}", self.reward)
        _check(self.step_penalty >= 0, "env.step_penalty must be >= 0", self.step_penalty)
        _check(self.reset_actions >= 0, "env.reset_actions must be >= 0", self.reset_actions)
        _check(self.target_range >= 0, "env.target_range must be >= 0", self.target_range)
        _check(self.sim_dt > 0, "env.sim_dt must be > 0", self.sim_dt)
        ratio = self.ctrl_dt / self.sim_dt
        _check(
            ratio >= 1 and abs(ratio - round(ratio)) < 1e-6,
            "env.ctrl_dt must be a positive multiple of env.sim_dt",
            self.ctrl_dt,
        )


def _check(ok: bool, message: str, value: Any) -> None:
    if not ok:
        raise ValueError(f"{message}, got {value!r}")


def load_model(sim_dt: float) -> mujoco.MjModel:
    """The Panda MJCF with the reach task's physics options applied."""
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    model.opt.timestep = sim_dt
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT
    return model


class PandaReach(Env):
    """Reach task for one arm; `jax.vmap` it over environments.

    Observation [30]: target t (3, m), joint angles (7, rad), joint velocities over their limits (7),
    gripper position g (3, m), t - g (3, m), previous action (7). Action [7] in [-1, 1].
    `state.metrics` holds the running episode values (success, steps, JD, CD, OC, return, distance);
    on a step with `done` they are the finished episode's values.
    """

    def __init__(self, config: ReachConfig = ReachConfig()):
        self.config = config
        self.mj_model = load_model(config.sim_dt)
        self.sys = mjx.put_model(self.mj_model)
        self._data0 = mjx.make_data(self.mj_model)
        self._substeps = int(round(config.ctrl_dt / config.sim_dt))
        self._speed = jnp.asarray(config.max_speed * panda.VEL_LIMIT, jnp.float32)

    @property
    def observation_size(self) -> int:
        return 30

    @property
    def action_size(self) -> int:
        return 7

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def episode_length(self) -> int:
        return self.config.max_steps

    @property
    def dt(self) -> float:
        return self.config.ctrl_dt

    def reset(self, rng: jax.Array) -> State:
        cfg = self.config
        rng, key_walk, key_target = jax.random.split(rng, 3)
        walk = jax.random.uniform(key_walk, (cfg.reset_actions, 7), minval=-1.0, maxval=1.0)
        q = jnp.asarray(panda.HOME, jnp.float32)
        for step in walk * self._speed * cfg.ctrl_dt:
            q = jnp.clip(q + step, panda.Q_MIN, panda.Q_MAX)
        q_goal = panda.HOME + jax.random.uniform(key_target, (7,), minval=-1.0, maxval=1.0) * cfg.target_range
        target = panda.gripper_pose(jnp.clip(q_goal, panda.Q_MIN, panda.Q_MAX).astype(jnp.float32)).pos
        data = self._data0.replace(qpos=q, qvel=jnp.zeros(7), ctrl=jnp.zeros(7))
        pose = panda.gripper_pose(q)
        zero = jnp.zeros(())
        info = {
            "rng": rng,
            "target": target,
            "prev_action": jnp.zeros(7),
            "gripper_pos": pose.pos,
            "gripper_quat": pose.quat,
            "episode_steps": zero,
            "jd": zero,
            "cd": zero,
            "oc": zero,
            "return": zero,
            "truncation": zero,
        }
        obs = self._observation(data, info)
        return State(data, obs, zero, zero, self._metrics(info, zero, target, pose.pos), info)

    def step(self, state: State, action: jax.Array) -> State:
        cfg = self.config
        info = state.info
        action = jnp.clip(action, -1.0, 1.0)
        data = self._physics(state.pipeline_state, action * self._speed)
        pose = panda.gripper_pose(data.qpos)

        jd = info["jd"] + metrics.joint_step(state.pipeline_state.qpos, data.qpos)
        cd = info["cd"] + metrics.cartesian_step(info["gripper_pos"], pose.pos)
        oc = info["oc"] + metrics.orientation_step(info["gripper_quat"], pose.quat)
        steps = info["episode_steps"] + 1
        distance = jnp.linalg.norm(info["target"] - pose.pos)
        success = distance <= cfg.distance_threshold
        boost = {"const": 0.0, "joint": jd, "cartes": cd, "orient": oc}[cfg.reward]
        reward = jnp.where(success, cfg.boost - boost, -cfg.step_penalty)

        broken = ~(jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel)))
        reward = jnp.where(broken, 0.0, reward)
        success = success & ~broken
        timeout = steps >= cfg.max_steps
        done = success | timeout | broken
        truncation = (timeout | broken) & ~success

        new_info = {
            **info,
            "prev_action": action,
            "gripper_pos": pose.pos,
            "gripper_quat": pose.quat,
            "episode_steps": steps,
            "jd": jd,
            "cd": cd,
            "oc": oc,
            "return": info["return"] + reward,
            "truncation": truncation.astype(jnp.float32),
        }
        # A broken state keeps its last finite values; it is reset at the episode boundary.
        kept = {**info, "episode_steps": steps, "truncation": new_info["truncation"]}
        new_info = jax.tree.map(lambda k, n: jnp.where(broken, k, n), kept, new_info)
        obs = jnp.where(broken, state.obs, self._observation(data, new_info))
        done = done.astype(jnp.float32)
        m = self._metrics(new_info, success.astype(jnp.float32), info["target"], new_info["gripper_pos"])
        m = {**state.metrics, **m}  # keep keys a wrapper added (brax's trainers add "reward")
        return state.replace(pipeline_state=data, obs=obs, reward=reward, done=done, metrics=m, info=new_info)

    def _physics(self, data: mjx.Data, velocity: jax.Array) -> mjx.Data:
        """Ramp the velocity servos to `velocity: [7]` (rad/s) over one control period."""
        q, start = data.qpos, data.ctrl
        dt = self.config.ctrl_dt
        # The ramp from the previous command v0 to v1 travels (v0 + v1) dt / 2 and stopping from v1
        # in the next period another v1 dt / 2: v1 is clipped so that both together fit the room
        # left to each limit, so a limit is never crossed even if the next command is zero.
        room_up, room_down = jnp.maximum(panda.Q_MAX - q, 0.0), jnp.maximum(q - panda.Q_MIN, 0.0)
        velocity = jnp.clip(velocity, -room_down / dt - start / 2, room_up / dt - start / 2)
        fractions = jnp.arange(1, self._substeps + 1, dtype=jnp.float32) / self._substeps

        def substep(d, fraction):
            return mjx.step(self.sys, d.replace(ctrl=start + (velocity - start) * fraction)), None

        data, _ = jax.lax.scan(substep, data, fractions)
        return data

    def _observation(self, data: mjx.Data, info: dict) -> jax.Array:
        target, gripper = info["target"], info["gripper_pos"]
        return jnp.concatenate(
            [target, data.qpos, data.qvel / panda.VEL_LIMIT, gripper, target - gripper, info["prev_action"]]
        ).astype(jnp.float32)

    @staticmethod
    def _metrics(info: dict, success: jax.Array, target: jax.Array, gripper: jax.Array) -> dict:
        return {
            "success": success,
            "steps": info["episode_steps"],
            "jd": info["jd"],
            "cd": info["cd"],
            "oc": info["oc"],
            "return": info["return"],
            "distance": jnp.linalg.norm(target - gripper),
        }
