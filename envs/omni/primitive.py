"""Omni-base movement primitives: drive the base to a displacement of its start pose.

The hierarchical navigation paper's lower layer: eight primitives, forward, backward, right and
left by 1 m and by 0.25 m, each learned as its own control task. Here one goal-conditioned env
covers those named in `primitives` (all eight by default; one name gives a single-primitive env):
every episode draws one of them and observes which. The state is the pose (x, y, yaw) relative to
the start frame, the goal (dx, dy, 0) of the primitive; the reward of every control step is the
paper's saturated exp(-|s - s_goal|^2 / (2 c^2)) with c = `reward_c` (yaw in rad), plus, with
`precision_c` > 0, a second term of that width for the last centimetres. An episode is
`max_steps` control periods of `ctrl_dt` s (the paper: 10 actions, each held 1 s); the final pose
gives the distance and angle errors, and success means both within `success_distance` (m) and
`success_angle` (deg).

Physics is MJX on `envs/omni/omni.xml`: an action is the three wheel-speed commands in [-1, 1] of
`MAX_WHEEL_SPEED` (the paper's +-827 motor rpm); the motors, the tyres' grip and the rollers'
resistance move the base (see the MJCF), so a payload (`payload_mass` kg at (`payload_x`,
`payload_y`) m) changes what a command does.
"""

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State
from mujoco import mjx

from envs.omni import model as omni_model
from mjxrl.geometry import omni

# name -> (dx, dy) in the start frame (m); x forward, y left. The paper's Table 1 order.
PRIMITIVES = {
    "forward_1m": (1.0, 0.0),
    "backward_1m": (-1.0, 0.0),
    "right_1m": (0.0, -1.0),
    "left_1m": (0.0, 1.0),
    "forward_25cm": (0.25, 0.0),
    "backward_25cm": (-0.25, 0.0),
    "right_25cm": (0.0, -0.25),
    "left_25cm": (0.0, 0.25),
}
PRIMITIVE_INDEX = {name: i for i, name in enumerate(PRIMITIVES)}  # the one-hot's order
# The paper's Table 1 (PILCO on the Robotino): mean distance error (cm), mean angle error (deg),
# successful runs / runs.
PAPER_TABLE1 = {
    "forward_1m": (1.7, 0.42, 3, 3),
    "backward_1m": (1.48, 0.57, 1, 1),
    "right_1m": (2.97, 0.0, 1, 1),
    "left_1m": (2.28, 1.2, 1, 1),
    "forward_25cm": (2.49, 0.90, 3, 3),
    "backward_25cm": (0.98, 0.23, 1, 1),
    "right_25cm": (3.13, 0.8, 1, 1),
    "left_25cm": (1.0, 0.8, 1, 2),
}


def _check(ok: bool, message: str, value: Any) -> None:
    if not ok:
        raise ValueError(f"{message}, got {value!r}")


@dataclasses.dataclass(frozen=True)
class PrimitiveConfig:
    """Defaults of the primitive task; hydra's `env.*` keys override them."""

    primitives: str = "all"  # all, or comma-separated names of PRIMITIVES
    ctrl_dt: float = 1.0  # s each action is held (paper: 1 s)
    max_steps: int = 10  # actions per episode (paper: 10)
    sim_dt: float = 0.01  # s per physics step
    reward_c: float = 0.25  # width c of the saturated reward (paper: 0.25)
    precision_c: float = 0.0  # width of an added narrow reward term (0: the paper's reward alone)
    success_distance: float = 0.02  # m
    success_angle: float = 2.0  # deg
    start_noise: float = 0.0  # start pose offset, U(-n, n) in x and y (m) and in yaw (rad)
    payload_mass: float = 0.0  # kg (0: no payload)
    payload_x: float = 0.10  # m, payload position on the deck (forward)
    payload_y: float = 0.05  # m (left)
    traction_mu: float = 0.6  # tyre friction coefficient: grip = mu x the wheel's normal load

    def __post_init__(self):
        names = self.names()
        unknown = [n for n in names if n not in PRIMITIVES]
        _check(
            not unknown and names,
            f"env.primitives must be 'all' or names from {', '.join(PRIMITIVES)}",
            self.primitives,
        )
        _check(
            self.ctrl_dt > 0 and self.sim_dt > 0, "env.ctrl_dt and env.sim_dt must be > 0", (self.ctrl_dt, self.sim_dt)
        )
        ratio = self.ctrl_dt / self.sim_dt
        _check(
            ratio >= 1 and abs(ratio - round(ratio)) < 1e-6,
            "env.ctrl_dt must be a multiple of env.sim_dt",
            self.ctrl_dt,
        )
        _check(self.max_steps >= 1, "env.max_steps must be >= 1", self.max_steps)
        _check(self.reward_c > 0, "env.reward_c must be > 0", self.reward_c)
        _check(self.precision_c >= 0, "env.precision_c must be >= 0", self.precision_c)
        _check(
            self.success_distance > 0 and self.success_angle > 0,
            "env.success_distance and env.success_angle must be > 0",
            (self.success_distance, self.success_angle),
        )
        _check(self.start_noise >= 0, "env.start_noise must be >= 0", self.start_noise)
        _check(self.payload_mass >= 0, "env.payload_mass must be >= 0", self.payload_mass)
        _check(self.traction_mu > 0, "env.traction_mu must be > 0", self.traction_mu)
        loads = omni_model.wheel_loads(self.payload_mass, (self.payload_x, self.payload_y))
        _check(
            bool((loads > 0).all()),
            "env.payload_x/payload_y put the payload where it lifts a wheel; keep it inside the wheels' triangle",
            (self.payload_x, self.payload_y),
        )

    def names(self) -> list[str]:
        return list(PRIMITIVES) if self.primitives == "all" else [n for n in self.primitives.split(",") if n]


def wrap(angle: jax.Array) -> jax.Array:
    return (angle + jnp.pi) % (2 * jnp.pi) - jnp.pi


class OmniPrimitive(Env):
    """Movement primitives of the omni base; `jax.vmap` it over environments.

    Observation [18]: the goal's offset in the base's frame (2, m), the yaw error (rad), the base's
    velocity in its frame (vx, vy in m/s, yaw rate in rad/s), the motors' filtered commands over
    their bound (3), the primitive one-hot over all eight (8), the fraction of the episode left.
    Action [3] in [-1, 1]: wheel speeds over `omni.MAX_WHEEL_SPEED`.
    `state.metrics`: success, dist_err (m), angle_err (rad), primitive (index into PRIMITIVES),
    steps, return; on a step with `done` they are the finished episode's values.
    """

    def __init__(self, config: PrimitiveConfig = PrimitiveConfig()):
        self.config = config
        self.mj_model = omni_model.build(
            config.sim_dt, config.payload_mass, (config.payload_x, config.payload_y), config.traction_mu
        )
        self.sys = mjx.put_model(self.mj_model)
        self._data0 = mjx.make_data(self.mj_model)
        self._substeps = int(round(config.ctrl_dt / config.sim_dt))
        self.primitive_names = config.names()
        self._indices = jnp.asarray([PRIMITIVE_INDEX[n] for n in self.primitive_names], jnp.int32)
        self._goals = jnp.asarray([PRIMITIVES[n] for n in PRIMITIVES], jnp.float32)  # [8, 2]

    @property
    def observation_size(self) -> int:
        return 18

    @property
    def action_size(self) -> int:
        return 3

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def action_scale(self):
        """Wheel speed (rad/s) of an action of 1."""
        return [omni.MAX_WHEEL_SPEED] * 3

    @property
    def episode_length(self) -> int:
        return self.config.max_steps

    @property
    def dt(self) -> float:
        return self.config.ctrl_dt

    def reset(self, rng: jax.Array) -> State:
        rng, key_primitive, key_start = jax.random.split(rng, 3)
        choice = jax.random.randint(key_primitive, (), 0, self._indices.shape[0])
        return self.reset_to(self._indices[choice], key_start, rng)

    def reset_to(
        self,
        primitive: jax.Array,
        key_start: jax.Array,
        rng: jax.Array | None = None,
        start: jax.Array | None = None,
        goal: jax.Array | None = None,
    ) -> State:
        """An episode of primitive `primitive` (index into PRIMITIVES), its start offset from `key_start`.

        `start` and `goal` (x, y, yaw; optional) place it in a larger frame, as navigation does: the
        base starts at rest exactly at `start` (no start offset), and the goal defaults to the start
        plus the primitive's displacement in the start's frame.
        """
        if start is None:
            noise = jax.random.uniform(key_start, (3,), minval=-1.0, maxval=1.0) * self.config.start_noise
            nominal = jnp.zeros(3)
        else:
            noise, nominal = jnp.zeros(3), jnp.asarray(start, jnp.float32)
        if goal is None:
            dx, dy = self._goals[primitive, 0], self._goals[primitive, 1]
            c, s = jnp.cos(nominal[2]), jnp.sin(nominal[2])
            goal = nominal + jnp.stack([c * dx - s * dy, s * dx + c * dy, 0.0])
        pose = nominal + noise
        data = self._data0.replace(qpos=self._data0.qpos.at[:3].set(pose))
        zero = jnp.zeros(())
        info = {
            "rng": key_start if rng is None else rng,
            "goal": jnp.asarray(goal, jnp.float32),
            "primitive": jnp.asarray(primitive, jnp.int32),
            "episode_steps": zero,
            "return": zero,
            "truncation": zero,
        }
        obs = self._observation(data, info)
        return State(data, obs, zero, zero, self._metrics(data, info, zero), info)

    def step(self, state: State, action: jax.Array) -> State:
        return self._step(state, action, 0)[0]

    def step_recording(self, state: State, action: jax.Array, every: int) -> tuple[State, jax.Array]:
        """`step`, and the pose (x, y, yaw) after every `every` physics steps: [substeps // every, 3]."""
        return self._step(state, action, every)

    def _step(self, state: State, action: jax.Array, every: int) -> tuple[State, jax.Array]:
        cfg = self.config
        info = state.info
        command = jnp.clip(action, -1.0, 1.0) * omni.MAX_WHEEL_SPEED
        data, poses = self._physics(state.pipeline_state, command, every)
        error = self._error(data.qpos, info["goal"])
        sq = jnp.sum(error**2)
        reward = jnp.exp(-sq / (2 * cfg.reward_c**2))
        if cfg.precision_c > 0:
            reward = reward + jnp.exp(-sq / (2 * cfg.precision_c**2))
        broken = ~(jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel)))
        reward = jnp.where(broken, 0.0, reward)
        steps = info["episode_steps"] + 1
        done = (steps >= cfg.max_steps) | broken
        new_info = {
            **info,
            "episode_steps": steps,
            "return": info["return"] + reward,
            "truncation": broken.astype(jnp.float32),
        }
        data = jax.tree.map(lambda old, new: jnp.where(broken, old, new), state.pipeline_state, data)
        obs = self._observation(data, new_info)
        last = (steps >= cfg.max_steps) & ~broken
        success = self._success(data, new_info) & last
        m = {**state.metrics, **self._metrics(data, new_info, success.astype(jnp.float32))}
        new = state.replace(
            pipeline_state=data, obs=obs, reward=reward, done=done.astype(jnp.float32), metrics=m, info=new_info
        )
        return new, poses

    def _physics(self, data: mjx.Data, command: jax.Array, every: int = 0) -> tuple[mjx.Data, jax.Array]:
        ctrl = jnp.concatenate([command, jnp.zeros(self.mj_model.nu - 3)])
        data = data.replace(ctrl=ctrl)

        def substep(d, _):
            d = mjx.step(self.sys, d)
            return d, (d.qpos[:3] if every else None)

        data, poses = jax.lax.scan(substep, data, None, length=self._substeps)
        return data, (poses[every - 1 :: every] if every else jnp.zeros((0, 3)))

    @staticmethod
    def _error(qpos: jax.Array, goal: jax.Array) -> jax.Array:
        return jnp.stack([qpos[0] - goal[0], qpos[1] - goal[1], wrap(qpos[2] - goal[2])])

    def _success(self, data: mjx.Data, info: dict) -> jax.Array:
        e = self._error(data.qpos, info["goal"])
        return (jnp.linalg.norm(e[:2]) <= self.config.success_distance) & (
            jnp.abs(e[2]) <= jnp.deg2rad(self.config.success_angle)
        )

    def _observation(self, data: mjx.Data, info: dict) -> jax.Array:
        x, y, yaw = data.qpos[0], data.qpos[1], data.qpos[2]
        c, s = jnp.cos(yaw), jnp.sin(yaw)
        to_goal = info["goal"][:2] - jnp.stack([x, y])
        goal_body = jnp.stack([c * to_goal[0] + s * to_goal[1], -s * to_goal[0] + c * to_goal[1]])
        yaw_error = wrap(info["goal"][2] - yaw)
        v = data.qvel
        v_body = jnp.stack([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])
        commands = data.act / omni.MAX_WHEEL_SPEED
        one_hot = jax.nn.one_hot(info["primitive"], len(PRIMITIVES))
        left = 1.0 - info["episode_steps"] / self.config.max_steps
        return jnp.concatenate([goal_body, yaw_error[None], v_body, commands, one_hot, left[None]]).astype(jnp.float32)

    def _metrics(self, data: mjx.Data, info: dict, success: jax.Array) -> dict:
        e = self._error(data.qpos, info["goal"])
        return {
            "success": success,
            "dist_err": jnp.linalg.norm(e[:2]),
            "angle_err": jnp.abs(e[2]),
            "primitive": info["primitive"].astype(jnp.float32),
            "steps": info["episode_steps"],
            "return": info["return"],
        }
