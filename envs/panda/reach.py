"""Panda reach: bring the gripper within `distance_threshold` of a random target.

The task of panda-arm-rl-vs-planners-thesis (chapter 4): state s = (t, theta), an action is a vector
of joint velocities bounded by `max_speed` (a fraction of the Panda's velocity limits), an episode
ends at the target or after `max_steps`, and the reward is sparse: `-step_penalty` per step and the
boost f(p) on success, with f one of
  const:  c            joint:  c - JD(p)
  cartes: c - CD(p)    orient: c - OC(p)
(p the episode's path so far, c = `boost`).

Obstacles (`env.scene`, see `envs/panda/scene.py`) and the robot's own links are checked with the
shared collision model (`robots.collision`) after every control step: a collision adds
`collision_reward` (thesis: -1000) and, with `collision_ends`, ends the episode. `shaping` > 0 adds
shaping x the step's progress towards the target (not in the thesis). Obstacles take no
part in the MJX physics (the arm is not pushed back by them); the penalty and the episode's end are
how the task knows them, as in the thesis. Sampled obstacle parameters are part of the observation.

Physics is MJX: each control step ramps the velocity servos from the previous command to the new one
over `ctrl_dt / sim_dt` physics steps. The command is clipped so that no joint can be carried past
its limit within one control period, which is why the model's limit constraints are disabled.
"""

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import State
from mujoco import mjx

from envs.base import Camera, Marker, Task
from envs.panda import scene as scenes
from robots import collision, metrics, panda
from robots.panda import MODEL_PATH

REWARDS = ("const", "joint", "cartes", "orient")


@dataclasses.dataclass(frozen=True)
class ReachConfig:
    """Defaults of the reach task; the command line's `env.*` keys override them."""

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
    scene: str = "none"  # a built-in scene (none, cuboid, pole, wall, stick, poles) or a scene .yaml file
    # Added on every step in collision. The thesis used -1000; against a boost of 10 that broke SAC on
    # the plain reach task (success 0.04 against 1.0 without collisions: the first -1000 transitions
    # sent the critic's estimates astray), so the default is the boost's size. env.collision_reward=-1000
    # gives the thesis' setting.
    collision_reward: float = -10.0
    # Added on every step: shaping x (the gripper's distance to the target before the step - after it),
    # a difference of potentials: over an episode it sums to shaping x (start distance - final distance),
    # so it pays for progress, never for wandering. 0 (the thesis): the sparse reward alone.
    shaping: float = 0.0
    collision_ends: bool = True  # a collision ends the episode
    self_collision: bool = True  # collisions of the arm with itself count too
    clearance_obs: bool = False  # observe each link's distance to the nearest obstacle (9 values)
    target_tries: int = 64  # candidate targets per reset; the first reachable collision-free one is used

    def __post_init__(self):
        _check(0.0 < self.max_speed <= 1.0, "env.max_speed must be in (0, 1]", self.max_speed)
        _check(self.max_steps >= 1, "env.max_steps must be >= 1", self.max_steps)
        _check(self.distance_threshold > 0, "env.distance_threshold must be > 0", self.distance_threshold)
        _check(self.reward in REWARDS, f"env.reward must be one of {', '.join(REWARDS)}", self.reward)
        _check(self.step_penalty >= 0, "env.step_penalty must be >= 0", self.step_penalty)
        _check(self.shaping >= 0, "env.shaping must be >= 0", self.shaping)
        _check(self.reset_actions >= 0, "env.reset_actions must be >= 0", self.reset_actions)
        _check(self.target_range >= 0, "env.target_range must be >= 0", self.target_range)
        _check(self.sim_dt > 0, "env.sim_dt must be > 0", self.sim_dt)
        _check(self.target_tries >= 1, "env.target_tries must be >= 1", self.target_tries)
        scenes.load(self.scene)  # raises one clear line for a bad scene
        ratio = self.ctrl_dt / self.sim_dt
        _check(
            ratio >= 1 and abs(ratio - round(ratio)) < 1e-6,
            "env.ctrl_dt must be a positive multiple of env.sim_dt",
            self.ctrl_dt,
        )


# The obstacle scenes as envs of their own: env=panda_<scene>. Longer episodes (ways round an obstacle
# are longer); the wall's targets lie in a small region behind it, so more candidates are drawn.
SCENE_ENVS = {
    "panda_cuboid": {"scene": "cuboid", "max_steps": 100},
    "panda_pole": {"scene": "pole", "max_steps": 100},
    "panda_wall": {"scene": "wall", "max_steps": 100, "target_range": 0.7, "target_tries": 256},
    "panda_stick": {"scene": "stick", "max_steps": 100},
    "panda_poles": {"scene": "poles", "max_steps": 100},
}


def scene_config(env_name: str) -> type:
    """The ReachConfig subclass of `env_name` in SCENE_ENVS: the same keys, other defaults."""
    fields = [(k, type(v), dataclasses.field(default=v)) for k, v in SCENE_ENVS[env_name].items()]
    name = "".join(part.title() for part in env_name.split("_")) + "Config"
    return dataclasses.make_dataclass(name, fields, bases=(ReachConfig,), frozen=True)


def _check(ok: bool, message: str, value: Any) -> None:
    if not ok:
        raise ValueError(f"{message}, got {value!r}")


def load_model(sim_dt: float) -> mujoco.MjModel:
    """The Panda MJCF with the reach task's physics options applied."""
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    model.opt.timestep = sim_dt
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT
    return model


class PandaReach(Task):
    """Reach task for one arm; `jax.vmap` it over environments.

    Observation [30 + V (+ 9)]: target t (3, m), joint angles (7, rad), joint velocities over their
    limits (7), gripper position g (3, m), t - g (3, m), previous action (7), then the scene's V
    sampled obstacle parameters and, with `clearance_obs`, each link's distance to the nearest
    obstacle (m, clipped to 1). Action [7] in [-1, 1].
    `state.metrics` holds the running episode values (success, JD, CD, OC, distance, collisions =
    steps in collision, and the return and steps of `Task`); on a step with `done` they are the
    finished episode's values.
    """

    episode_metrics = ("success", "jd", "cd", "oc", "collisions")
    traceable = (
        "max_speed",
        "distance_threshold",
        "reward",
        "boost",
        "step_penalty",
        "collision_reward",
        "collision_ends",
        "target_range",
        "shaping",
    )
    choices = {"reward": REWARDS}

    WALK_TRIES = 1  # candidate start walks per reset; the first collision-free one is used
    COLLISION_TRIES = 4  # candidate targets per reset checked for collisions

    def __init__(self, config: ReachConfig = ReachConfig()):
        self.config = config
        self.scene = scenes.load(config.scene)
        self.setup_mjx(load_model(config.sim_dt), config.sim_dt, config.ctrl_dt, self._servo_physics)
        self._draw_from = jax.jit(self._draw_with)  # the same for a draw of `sample_problem`

    @property
    def _speed(self) -> jax.Array:
        return jnp.asarray(self.config.max_speed * panda.VEL_LIMIT, jnp.float32)

    @property
    def observation_size(self) -> int:
        return 30 + self.scene.num_variables + (collision.NUM_FRAMES if self.config.clearance_obs else 0)

    @property
    def action_size(self) -> int:
        return 7

    @property
    def action_scale(self):
        """Joint velocity (rad/s) of an action of 1: the command is clipped action x this."""
        return self.config.max_speed * panda.VEL_LIMIT

    def markers(self, info: dict) -> list[Marker]:
        """The target (green sphere of the success radius) and the episode's obstacles (red)."""
        green, red = (0.1, 0.75, 0.25, 0.6), (0.85, 0.2, 0.15, 0.8)
        out = [Marker("sphere", (self.config.distance_threshold, 0, 0), green, tuple(map(float, info["target"])))]
        obstacles = jax.device_get(info["obstacles"])
        real = collision.Obstacles.real
        out += [Marker("box", tuple(b[3:]), red, tuple(b[:3])) for b in real(obstacles.boxes)]
        out += [Marker("sphere", (s[3], 0, 0), red, tuple(s[:3])) for s in real(obstacles.spheres)]
        out += [Marker("capsule", (c[6], 0, 0), red, fromto=tuple(c[:6])) for c in real(obstacles.capsules)]
        return out

    def camera(self, info: dict) -> Camera:
        return Camera(lookat=(0.3, 0.0, 0.45), distance=2.0, azimuth=140.0, elevation=-22.0)

    def caption(self, metrics: dict) -> str:
        ok = "success" if metrics.get("success", 0) > 0 else "no success"
        return f"{ok}   path JD {metrics['jd']:.2f} rad, CD {metrics['cd']:.2f} m, {int(metrics['steps'])} steps"

    @property
    def episode_length(self) -> int:
        return self.config.max_steps

    @property
    def dt(self) -> float:
        return self.config.ctrl_dt

    def _clearance(self, q: jax.Array, obstacles: collision.Obstacles) -> jax.Array:
        return collision.clearance(q, obstacles, self.config.self_collision)

    def sample_problem(self, key: jax.Array) -> dict:
        """A configuration of the task: the episode's obstacles, their observed parameters, a target.

        Targets are the gripper position of a random joint vector (home + U(-r, r) per joint) that
        is collision-free and, where the scene names a target region, puts the gripper inside it.
        Of `target_tries` candidates, the first `COLLISION_TRIES` inside the region are checked for
        collisions and the first free one is used. A draw whose candidates all fail, or whose
        obstacles cover home (every start walk falls back to it), is drawn again, obstacles and all,
        until one satisfies the scene: every configuration does (`check_satisfiable` refuses a scene
        where none can).
        """

        def draw(carry):  # the first draw from `key` itself, then from keys split off it
            k, _, _ = carry
            problem, ok = self._draw(k)
            return jax.random.split(k)[0], problem, ok

        # the draw is traced once, inside the loop (its body runs at least once)
        blank = jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), jax.eval_shape(self._draw, key)[0])
        _, problem, _ = jax.lax.while_loop(lambda c: ~c[2], draw, (key, blank, jnp.asarray(False)))
        return problem

    def _draw(self, key: jax.Array) -> tuple[dict, jax.Array]:
        """One draw of `sample_problem`: (configuration, whether it satisfies the scene)."""
        return self._draw_from(key, jnp.asarray(self.config.target_range, jnp.float32))

    def _draw_with(self, key: jax.Array, target_range: jax.Array) -> tuple[dict, jax.Array]:
        cfg = self.config
        key_obstacles, key_target = jax.random.split(key)
        obstacles, variables = self.scene.sample(key_obstacles)
        tries = min(self.COLLISION_TRIES, cfg.target_tries)
        draws = cfg.target_tries if self.scene.target_low is not None else tries
        offsets = jax.random.uniform(key_target, (draws, 7), minval=-1.0, maxval=1.0)
        q_goal = jnp.clip(panda.HOME + offsets * target_range, panda.Q_MIN, panda.Q_MAX).astype(jnp.float32)
        targets = jax.vmap(lambda q: panda.gripper_pose(q).pos)(q_goal)
        inside = jnp.ones(draws, bool)
        if self.scene.target_low is not None:
            inside = jnp.all((targets >= self.scene.target_low) & (targets <= self.scene.target_high), axis=-1)
        # the first `tries` candidates inside the region (padded with the last candidate)
        (first,) = jnp.nonzero(inside, size=tries, fill_value=draws - 1)
        ok = inside[first] & jax.vmap(lambda q: self._clearance(q, obstacles) >= 0.0)(q_goal[first])
        pick = jnp.where(jnp.any(ok), first[jnp.argmax(ok)], draws - 1)
        home_free = self._clearance(jnp.asarray(panda.HOME, jnp.float32), obstacles) >= 0.0
        problem = {"obstacles": obstacles, "scene_obs": variables, "target": targets[pick], "goal_q": q_goal[pick]}
        return problem, jnp.any(ok) & home_free

    SATISFIABLE_DRAWS = 512  # draws `check_satisfiable` tries

    def check_satisfiable(self) -> float:
        """The fraction of single draws that satisfy the scene; a ValueError (one line) when none of
        `SATISFIABLE_DRAWS` does, since `sample_problem` would then draw forever."""
        keys = jax.random.split(jax.random.PRNGKey(0), self.SATISFIABLE_DRAWS)
        fraction = float(jnp.mean(jax.jit(jax.vmap(lambda k: self._draw(k)[1]))(keys)))
        if fraction == 0.0:
            cfg = self.config
            region = "" if self.scene.target_low is None else " inside its target region"
            raise ValueError(
                f"scene {cfg.scene!r} is unsatisfiable: none of {self.SATISFIABLE_DRAWS} draws of "
                f"{cfg.target_tries} candidate targets (env.target_range={cfg.target_range}) put a collision-free "
                f"gripper{region} with home collision-free; widen env.target_range or the region, or move the obstacles"
            )
        return fraction

    def start_configuration(self, key: jax.Array, obstacles: collision.Obstacles) -> jax.Array:
        """Home, then `reset_actions` random actions (kinematically); home itself (collision-free in
        every configuration `sample_problem` draws) if that collides."""
        cfg = self.config
        walk = jax.random.uniform(key, (self.WALK_TRIES, cfg.reset_actions, 7), minval=-1.0, maxval=1.0)
        q = jnp.broadcast_to(jnp.asarray(panda.HOME, jnp.float32), (self.WALK_TRIES, 7))
        for i in range(cfg.reset_actions):
            q = jnp.clip(q + walk[:, i] * self._speed * cfg.ctrl_dt, panda.Q_MIN, panda.Q_MAX)
        ok = jax.vmap(lambda q: self._clearance(q, obstacles) >= 0.0)(q)
        home = jnp.asarray(panda.HOME, jnp.float32)
        return jnp.where(jnp.any(ok), q[jnp.argmax(ok)], home)

    def task_reset(self, rng: jax.Array) -> State:
        rng, key_problem, key_start = jax.random.split(rng, 3)
        return self._episode(self.sample_problem(key_problem), key_start, rng)

    def reset_to(self, problem: dict, key_start: jax.Array) -> State:
        """An episode of the configuration `problem` (from `sample_problem`), its start walk from `key_start`."""
        return self.begin(self._episode(problem, key_start, key_start))

    def _episode(self, problem: dict, key_start: jax.Array, rng: jax.Array) -> State:
        q = self.start_configuration(key_start, problem["obstacles"])
        data = self._data0.replace(qpos=q, qvel=jnp.zeros(7), ctrl=jnp.zeros(7))
        pose = panda.gripper_pose(q)
        zero = jnp.zeros(())
        info = {
            "rng": rng,
            "target": problem["target"],
            "obstacles": problem["obstacles"],
            "scene_obs": problem["scene_obs"],
            "prev_action": jnp.zeros(7),
            "gripper_pos": pose.pos,
            "gripper_quat": pose.quat,
            "jd": zero,
            "cd": zero,
            "oc": zero,
            "collisions": zero,
        }
        obs = self._observation(data, info)
        return State(data, obs, zero, zero, self._metrics(info, zero, problem["target"], pose.pos), info)

    def task_step(self, state: State, action: jax.Array) -> State:
        cfg = self.config
        info = state.info
        action = jnp.clip(action, -1.0, 1.0)
        data = self._physics(state.pipeline_state, action * self._speed)
        pose = panda.gripper_pose(data.qpos)

        jd = info["jd"] + metrics.joint_step(state.pipeline_state.qpos, data.qpos)
        cd = info["cd"] + metrics.cartesian_step(info["gripper_pos"], pose.pos)
        oc = info["oc"] + metrics.orientation_step(info["gripper_quat"], pose.quat)
        distance = jnp.linalg.norm(info["target"] - pose.pos)
        collided = self._clearance(data.qpos, info["obstacles"]) < 0.0
        success = (distance <= cfg.distance_threshold) & ~collided
        if isinstance(cfg.reward, str):
            boost = {"const": 0.0, "joint": jd, "cartes": cd, "orient": oc}[cfg.reward]
        else:  # traced: the index of the reward in REWARDS
            boost = jnp.stack([jnp.zeros_like(jd), jd, cd, oc])[cfg.reward]
        reward = jnp.where(success, cfg.boost - boost, -cfg.step_penalty)
        reward = reward + jnp.where(collided, cfg.collision_reward, 0.0)
        reward = reward + cfg.shaping * (jnp.linalg.norm(info["target"] - info["gripper_pos"]) - distance)

        done = (success | (collided & cfg.collision_ends)).astype(jnp.float32)
        new_info = {
            **info,
            "prev_action": action,
            "gripper_pos": pose.pos,
            "gripper_quat": pose.quat,
            "jd": jd,
            "cd": cd,
            "oc": oc,
            "collisions": info["collisions"] + collided,
        }
        obs = self._observation(data, new_info)
        m = self._metrics(new_info, success.astype(jnp.float32), info["target"], pose.pos)
        return state.replace(pipeline_state=data, obs=obs, reward=reward, done=done, metrics=m, info=new_info)

    def _servo_physics(self, data: mjx.Data, velocity: jax.Array) -> mjx.Data:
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
        parts = [target, data.qpos, data.qvel / panda.VEL_LIMIT, gripper, target - gripper, info["prev_action"]]
        parts.append(info["scene_obs"])
        if self.config.clearance_obs:
            parts.append(jnp.minimum(collision.frame_clearances(data.qpos, info["obstacles"]), 1.0))
        return jnp.concatenate(parts).astype(jnp.float32)

    @staticmethod
    def _metrics(info: dict, success: jax.Array, target: jax.Array, gripper: jax.Array) -> dict:
        return {
            "success": success,
            "jd": info["jd"],
            "cd": info["cd"],
            "oc": info["oc"],
            "collisions": info["collisions"],
            "distance": jnp.linalg.norm(target - gripper),
        }
