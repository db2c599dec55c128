"""Omni-base movement primitives: drive the base to a displacement of its start pose.

The hierarchical navigation paper's lower layer: eight primitives, forward, backward, right and
left by 1 m and by 0.25 m, each learned as its own control task. Here one goal-conditioned env
covers those named in `primitives` (all eight by default; one name gives a single-primitive env):
every episode draws one of them and observes which. The state is the pose (x, y, yaw) relative to
the start frame, the goal (dx, dy, 0) of the primitive; the reward of every control step is the
paper's saturated exp(-|s - s_goal|^2 / (2 c^2)) with c = `reward_c` (yaw in rad), plus, with
`precision_c` > 0, a second term of that width for the last centimetres, and with `path_cost` > 0
(beyond the paper) less `path_cost` x the distance (m) of the base's centre from the straight
segment from the start frame's origin to the goal, which keeps a move on its line. An episode is
`max_steps` control periods of `ctrl_dt` s (the paper: 10 actions, each held 1 s); the final pose
gives the distance and angle errors, and success means both within `success_distance` (m) and
`success_angle` (deg).

Physics is MJX on `robots/omni.xml`: an action is the three wheel-speed commands in [-1, 1] of
`MAX_WHEEL_SPEED` (the paper's +-827 motor rpm); the motors, the tyres' grip and the rollers'
resistance move the base (see the MJCF), so a payload (`payload_mass` kg at (`payload_x`,
`payload_y`) m) changes what a command does.

A payload-conditioned env (`payload_max` > 0, beyond the paper): every episode draws its payload's
mass from U(0, `payload_max`) kg and its position uniformly over a disc of `payload_reach` m on the
deck, sets them in the physics (the payload body's mass, position and inertia, and each wheel's
traction limit from the static wheel loads they give) and observes them, so one policy can drive
any payload in that range.
"""

import copy
import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from envs.base import Camera, Marker, Task
from robots import omni, omni_model
from robots.omni import PRIMITIVE_INDEX, PRIMITIVES


def _check(ok: bool, message: str, value: Any) -> None:
    if not ok:
        raise ValueError(f"{message}, got {value!r}")


@dataclasses.dataclass(frozen=True)
class PrimitiveConfig:
    """Defaults of the primitive task; the command line's `env.*` keys override them."""

    primitives: str = "all"  # all, or comma-separated names of PRIMITIVES
    ctrl_dt: float = 1.0  # s each action is held (paper: 1 s)
    max_steps: int = 10  # actions per episode (paper: 10)
    sim_dt: float = 0.01  # s per physics step
    reward_c: float = 0.25  # width c of the saturated reward (paper: 0.25)
    precision_c: float = 0.0  # width of an added narrow reward term (0: the paper's reward alone)
    path_cost: float = 0.0  # reward less this x the distance (m) off the origin-goal segment (0: none)
    success_distance: float = 0.02  # m
    success_angle: float = 2.0  # deg
    start_noise: float = 0.0  # start pose offset, U(-n, n) in x and y (m) and in yaw (rad)
    payload_mass: float = 0.0  # kg (0: no payload)
    payload_x: float = 0.10  # m, payload position on the deck (forward)
    payload_y: float = 0.05  # m (left)
    traction_mu: float = 0.6  # tyre friction coefficient: grip = mu x the wheel's normal load
    payload_max: float = 0.0  # kg: > 0 draws each episode's payload, U(0, payload_max), observed
    payload_reach: float = 0.12  # m: ... at a position uniform over a disc of this radius on the deck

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
        _check(self.path_cost >= 0, "env.path_cost must be >= 0", self.path_cost)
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

        _check(self.payload_max >= 0, "env.payload_max must be >= 0", self.payload_max)
        if self.payload_max > 0:
            _check(
                self.payload_mass == 0,
                "env.payload_mass must be 0 when env.payload_max draws the payload per episode",
                self.payload_mass,
            )
            _check(0 <= self.payload_reach <= 0.125, "env.payload_reach must be in [0, 0.125] m", self.payload_reach)
            rim = [(self.payload_reach * np.cos(a), self.payload_reach * np.sin(a)) for a in np.linspace(0, 6.3, 64)]
            _check(
                all((omni_model.wheel_loads(self.payload_max, xy) > 0).all() for xy in rim),
                "env.payload_max at env.payload_reach lifts a wheel; a lighter payload or a smaller reach",
                (self.payload_max, self.payload_reach),
            )

    @property
    def conditioned(self) -> bool:
        return self.payload_max > 0

    def names(self) -> list[str]:
        return list(PRIMITIVES) if self.primitives == "all" else [n for n in self.primitives.split(",") if n]


def off_segment(xy: jax.Array, goal: jax.Array) -> jax.Array:
    """The distance (m) of `xy` from the segment from the origin to `goal` (both (x, y))."""
    t = jnp.clip(jnp.dot(xy, goal) / jnp.maximum(jnp.dot(goal, goal), 1e-12), 0.0, 1.0)
    return jnp.linalg.norm(xy - t * goal)


def wrap(angle: jax.Array) -> jax.Array:
    return (angle + jnp.pi) % (2 * jnp.pi) - jnp.pi


class OmniPrimitive(Task):
    """Movement primitives of the omni base; `jax.vmap` it over environments.

    Observation [18]: the goal's offset in the base's frame (2, m), the yaw error (rad), the base's
    velocity in its frame (vx, vy in m/s, yaw rate in rad/s), the motors' filtered commands over
    their bound (3), the primitive one-hot over all eight (8), the fraction of the episode left;
    conditioned [21]: and the payload (mass / payload_max, x / 0.125 m, y / 0.125 m).
    Action [3] in [-1, 1]: wheel speeds over `omni.MAX_WHEEL_SPEED`.
    `state.metrics`: success, dist_err (m), angle_err (rad), primitive (index into PRIMITIVES), and
    the return and steps of `Task`; on a step with `done` they are the finished episode's values.
    A problem (`sample_problem`, `problem`) is {"primitive": index, "start": pose, "goal": pose},
    poses (x, y, yaw) in the world frame; navigation builds its own to chain primitives.
    The episode is judged at its horizon and observes its time left, so the horizon is terminal.
    """

    horizon_terminal = True

    episode_metrics = ("success", "dist_err", "angle_err")

    def __init__(self, config: PrimitiveConfig = PrimitiveConfig()):
        self.config = config
        model = omni_model.build(
            config.sim_dt, config.payload_mass, (config.payload_x, config.payload_y), config.traction_mu
        )
        self.setup_mjx(model, config.sim_dt, config.ctrl_dt, self._wheel_physics)
        self.primitive_names = config.names()
        self._indices = jnp.asarray([PRIMITIVE_INDEX[n] for n in self.primitive_names], jnp.int32)
        self._goals = jnp.asarray([PRIMITIVES[n] for n in PRIMITIVES], jnp.float32)  # [8, 2]
        self._payload_body = self.mj_model.body("payload").id
        self._traction = np.array([self.mj_model.actuator(f"traction{i + 1}").id for i in range(3)])

    @property
    def observation_size(self) -> int:
        return 21 if self.config.conditioned else 18

    @property
    def action_size(self) -> int:
        return 3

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

    @staticmethod
    def poses(state: State) -> jax.Array:
        """The bases' poses (x m, y m, yaw rad) [B, 3] of the batched `state`: what an episode's trace
        records (`episodes.run(..., trace=env.poses)`)."""
        return state.pipeline_state.qpos[:, :3]

    def problem(self, primitive: jax.Array, key: jax.Array) -> dict:
        """Primitive `primitive` (index into PRIMITIVES) from the origin, the start offset by U(-n, n) of
        `start_noise` in x, y and yaw (drawn from `key`); the goal is the nominal displacement."""
        dx, dy = self._goals[primitive, 0], self._goals[primitive, 1]
        noise = jax.random.uniform(key, (3,), minval=-1.0, maxval=1.0) * self.config.start_noise
        problem = {"primitive": jnp.asarray(primitive, jnp.int32), "start": noise, "goal": jnp.stack([dx, dy, 0.0])}
        if self.config.conditioned:
            problem["payload"] = self.draw_payload(jax.random.fold_in(key, 1))
        return problem

    def draw_payload(self, key: jax.Array) -> jax.Array:
        """(mass kg, x m, y m) of a conditioned env's payload: U(0, payload_max), uniform over the disc."""
        k_mass, k_radius, k_angle = jax.random.split(key, 3)
        mass = jax.random.uniform(k_mass, (), maxval=self.config.payload_max)
        radius = self.config.payload_reach * jnp.sqrt(jax.random.uniform(k_radius, ()))
        angle = jax.random.uniform(k_angle, (), maxval=2 * jnp.pi)
        return jnp.stack([mass, radius * jnp.cos(angle), radius * jnp.sin(angle)])

    def sample_problem(self, key: jax.Array) -> dict:
        key_primitive, key_start = jax.random.split(key)
        choice = jax.random.randint(key_primitive, (), 0, self._indices.shape[0])
        return self.problem(self._indices[choice], key_start)

    def task_reset(self, rng: jax.Array) -> State:
        rng, key_problem = jax.random.split(rng)
        return self._episode(self.sample_problem(key_problem), rng)

    def reset_to(self, problem: dict, key: jax.Array) -> State:
        """An episode of `problem`: the base at rest at its start pose, its goal pose to reach."""
        return self.begin(self._episode(problem, key))

    def _episode(self, problem: dict, rng: jax.Array) -> State:
        pose = jnp.asarray(problem["start"], jnp.float32)
        data = self._data0.replace(qpos=self._data0.qpos.at[:3].set(pose))
        zero = jnp.zeros(())
        info = {
            "rng": rng,
            "goal": jnp.asarray(problem["goal"], jnp.float32),
            "primitive": jnp.asarray(problem["primitive"], jnp.int32),
            "episode_steps": zero,
        }
        if self.config.conditioned or "payload" in problem:  # the physics carries it; conditioned: observed
            info["payload"] = jnp.asarray(problem.get("payload", jnp.zeros(3)), jnp.float32)
        obs = self._observation(data, info)
        return State(data, obs, zero, zero, self._metrics(data, info, zero), info)

    def task_step(self, state: State, action: jax.Array) -> State:
        cfg = self.config
        info = state.info
        command = jnp.clip(action, -1.0, 1.0) * omni.MAX_WHEEL_SPEED
        data = self._physics(state.pipeline_state, command, info.get("payload"))
        error = self._error(data.qpos, info["goal"])
        sq = jnp.sum(error**2)
        reward = jnp.exp(-sq / (2 * cfg.reward_c**2))
        if cfg.precision_c > 0:
            reward = reward + jnp.exp(-sq / (2 * cfg.precision_c**2))
        if cfg.path_cost > 0:
            reward = reward - cfg.path_cost * off_segment(data.qpos[:2], info["goal"][:2])
        steps = info["episode_steps"] + 1
        after = {**info, "episode_steps": steps}  # the observation's time left counts this step
        last = steps >= cfg.max_steps
        success = self._success(data, after) & last
        obs = self._observation(data, after)
        m = self._metrics(data, after, success.astype(jnp.float32))
        return state.replace(pipeline_state=data, obs=obs, reward=reward, done=jnp.zeros(()), metrics=m)

    def markers(self, info: dict) -> list[Marker]:
        g = jax.device_get(info["goal"])
        return [Marker("cylinder", (0.06, 0.002, 0.0), (0.1, 0.75, 0.25, 0.6), (float(g[0]), float(g[1]), 0.002))]

    def camera(self, info: dict) -> Camera:
        g = jax.device_get(info["goal"])
        reach = float((g[0] ** 2 + g[1] ** 2) ** 0.5)
        return Camera(
            lookat=(float(g[0]) / 2, float(g[1]) / 2, 0.0), distance=2.2 + 0.6 * reach, azimuth=90.0, elevation=-55.0
        )

    def caption(self, metrics: dict) -> str:
        ok = "success" if metrics.get("success", 0) > 0 else "no success"
        angle = float(jnp.rad2deg(metrics["angle_err"]))
        return f"{ok}   distance error {metrics['dist_err'] * 100:.1f} cm, angle error {angle:.1f} deg"

    def render_model(self):
        """The physics model, its payload box hidden when the env carries none."""
        model = copy.deepcopy(self.mj_model)
        if self.config.payload_mass <= 0:
            model.geom_rgba[model.geom("payload").id, 3] = 0.0
        return model

    def model_with(self, payload: jax.Array | None):
        """The MJX model carrying `payload` (mass, x, y): the payload body's mass, position and inertia
        (a 0.12 x 0.12 x 0.08 m box, as `omni_model.build`), and the traction limits mu x the static
        wheel loads. None: the env's own model."""
        if payload is None:
            return self.sys
        mass, xy = payload[0], payload[1:]
        limit = self.config.traction_mu * omni_model.wheel_loads(mass, xy, jnp)
        box = jnp.asarray(omni_model.PAYLOAD_BOX_INERTIA, jnp.float32)
        b = self._payload_body
        return self.sys.replace(
            body_mass=self.sys.body_mass.at[b].set(jnp.maximum(mass, 1e-6)),
            body_pos=self.sys.body_pos.at[b].set(jnp.stack([xy[0], xy[1], 0.1])),
            body_inertia=self.sys.body_inertia.at[b].set(jnp.maximum(mass * box, 1e-9)),
            actuator_forcerange=self.sys.actuator_forcerange.at[self._traction].set(jnp.stack([-limit, limit], 1)),
        )

    def _wheel_physics(self, data: mjx.Data, command: jax.Array, payload: jax.Array | None = None) -> mjx.Data:
        ctrl = jnp.concatenate([command, jnp.zeros(self.mj_model.nu - 3)])
        data = data.replace(ctrl=ctrl)
        sys = self.model_with(payload)
        data, _ = jax.lax.scan(lambda d, _: (mjx.step(sys, d), None), data, None, length=self._substeps)
        return data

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
        parts = [goal_body, yaw_error[None], v_body, commands, one_hot, left[None]]
        if self.config.conditioned:  # the payload, scaled to about [-1, 1]
            p = info["payload"]
            parts.append(jnp.stack([p[0] / self.config.payload_max, p[1] / 0.125, p[2] / 0.125]))
        return jnp.concatenate(parts).astype(jnp.float32)

    def _metrics(self, data: mjx.Data, info: dict, success: jax.Array) -> dict:
        e = self._error(data.qpos, info["goal"])
        return {
            "success": success,
            "dist_err": jnp.linalg.norm(e[:2]),
            "angle_err": jnp.abs(e[2]),
            "primitive": info["primitive"].astype(jnp.float32),
        }
