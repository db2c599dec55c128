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
shaping x the step's progress towards the target, `clearance_cost` > 0 a cost that grows as the arm
nears an obstacle within `clearance_margin` (neither in the thesis). Obstacles take no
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
    # Added on every step: -clearance_cost x max(0, 1 - d / clearance_margin), d the arm's distance to
    # the nearest obstacle (m; self-distances not counted): a cost that grows from 0 at the margin to
    # clearance_cost at contact, so the arm learns the obstacles' nearness before it touches them.
    # 0 (the thesis): none.
    clearance_cost: float = 0.0
    clearance_margin: float = 0.05  # m
    collision_ends: bool = True  # a collision ends the episode
    self_collision: bool = True  # collisions of the arm with itself count too
    clearance_obs: bool = False  # observe each link's distance to the nearest obstacle (9 values)
    target_tries: int = 256  # candidate targets per reset in a scene's target region; the first free one is used
    # Array shapes shared by the cells of one program (`PandaReach.padded` sets them where the cells'
    # scenes, horizons or observations differ, so that they are lanes of it; 0: this config's own):
    # obstacle rows per kind, observed scene parameters, the episode bound, and the clearance slot of the
    # observation (zeros while clearance_obs is off). A cell trained alone with its values is the same run.
    pad_boxes: int = 0
    pad_spheres: int = 0
    pad_capsules: int = 0
    pad_variables: int = 0
    pad_steps: int = 0
    pad_clearance: bool = False

    def __post_init__(self):
        _check(0.0 < self.max_speed <= 1.0, "env.max_speed must be in (0, 1]", self.max_speed)
        _check(self.max_steps >= 1, "env.max_steps must be >= 1", self.max_steps)
        _check(self.distance_threshold > 0, "env.distance_threshold must be > 0", self.distance_threshold)
        _check(self.reward in REWARDS, f"env.reward must be one of {', '.join(REWARDS)}", self.reward)
        _check(self.step_penalty >= 0, "env.step_penalty must be >= 0", self.step_penalty)
        _check(self.shaping >= 0, "env.shaping must be >= 0", self.shaping)
        _check(self.clearance_cost >= 0, "env.clearance_cost must be >= 0", self.clearance_cost)
        _check(self.clearance_margin > 0, "env.clearance_margin must be > 0 (m)", self.clearance_margin)
        _check(self.reset_actions >= 0, "env.reset_actions must be >= 0", self.reset_actions)
        _check(self.target_range >= 0, "env.target_range must be >= 0", self.target_range)
        _check(self.sim_dt > 0, "env.sim_dt must be > 0", self.sim_dt)
        _check(self.target_tries >= 1, "env.target_tries must be >= 1", self.target_tries)
        scene = scenes.load(self.scene)  # raises one clear line for a bad scene
        for name in PADS[:5]:
            _check(getattr(self, name) >= 0, f"env.{name} must be >= 0", getattr(self, name))
        pads = (self.pad_boxes, self.pad_spheres, self.pad_capsules)
        if any(pads):
            _check(
                all(p >= c for p, c in zip(pads, scene.counts(), strict=True)),
                f"env.pad_boxes/spheres/capsules must be at least scene {scene.name}'s obstacle rows {scene.counts()}",
                pads,
            )
        if self.pad_variables:
            _check(
                self.pad_variables >= scene.num_variables,
                f"env.pad_variables must be at least scene {scene.name}'s {scene.num_variables} observed parameters",
                self.pad_variables,
            )
        if self.pad_steps:
            _check(self.pad_steps >= self.max_steps, "env.pad_steps must be at least env.max_steps", self.pad_steps)
        ratio = self.ctrl_dt / self.sim_dt
        _check(
            ratio >= 1 and abs(ratio - round(ratio)) < 1e-6,
            "env.ctrl_dt must be a positive multiple of env.sim_dt",
            self.ctrl_dt,
        )


# The obstacle scenes as envs of their own: env=panda_<scene>. Longer episodes (ways round an obstacle
# are longer); the wall's targets lie behind it, further from home.
SCENE_ENVS = {
    "panda_cuboid": {"scene": "cuboid", "max_steps": 100},
    "panda_pole": {"scene": "pole", "max_steps": 100},
    "panda_wall": {"scene": "wall", "max_steps": 100, "target_range": 0.7},
    "panda_stick": {"scene": "stick", "max_steps": 100},
    "panda_poles": {"scene": "poles", "max_steps": 100},
}


PADS = ("pad_boxes", "pad_spheres", "pad_capsules", "pad_variables", "pad_steps", "pad_clearance")


def _shapes(c: ReachConfig) -> tuple:
    """The static shapes of `c`: obstacle rows per kind, observed slots, the episode bound, the
    clearance slot, and whether it draws `target_tries` candidates (a target region, or padded)."""
    scene = scenes.load(c.scene)
    pads = (c.pad_boxes, c.pad_spheres, c.pad_capsules)
    counts = tuple(max(p, n) for p, n in zip(pads, scene.counts(), strict=True))
    region = scene.target_low is not None or any(getattr(c, f) for f in PADS)
    variables, bound = max(c.pad_variables, scene.num_variables), max(c.pad_steps, c.max_steps)
    return (*counts, variables, bound, bool(c.pad_clearance or c.clearance_obs), region)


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
    sampled obstacle parameters (zeros in `pad_variables`' extra slots) and, with `clearance_obs` (or
    the slot of `pad_clearance`, zeros while it is off), each link's distance to the nearest obstacle
    (m, clipped to 1). Action [7] in [-1, 1].

    Scenes are data: the scene is traced as its `scenes.SceneArrays` (obstacle bounds padded to the
    `pad_*` rows, observed slots, target region), the horizon `max_steps` and `clearance_obs` too, so
    the cells of a table that differ in scene, horizon or clearance observation are lanes of one
    program (`padded` gives them common shapes).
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
        "clearance_cost",
        "clearance_margin",
        "scene",
        "max_steps",
        "clearance_obs",
    )
    choices = {"reward": REWARDS}
    shape_fields = PADS
    reward_only = (
        "reward",
        "boost",
        "step_penalty",
        "collision_reward",
        "shaping",
        "clearance_cost",
        "clearance_margin",
    )

    WALK_TRIES = 1  # candidate start walks per reset; the first collision-free one is used
    COLLISION_TRIES = 4  # candidate targets per reset checked for collisions

    def __init__(self, config: ReachConfig = ReachConfig()):
        self.config = config
        self.scene = scenes.load(config.scene)  # this config's own scene; its shapes unless padded
        *counts, self._variables, self._bound, self._clearance_slot, region = _shapes(config)
        self._counts = tuple(counts)
        # candidate targets of a draw: a padded env draws as many as a scene with a region would, so
        # that any scene can be its lane (the first candidates are the same whatever their number)
        self._tries = min(self.COLLISION_TRIES, config.target_tries)
        self._draws = config.target_tries if region else self._tries
        self._arrays: dict[str, scenes.SceneArrays] = {}
        self.setup_mjx(load_model(config.sim_dt), config.sim_dt, config.ctrl_dt, self._servo_physics)
        self._draw_from = jax.jit(self._draw_with)  # the same for a draw of `sample_problem`
        self._draws_ok = jax.jit(jax.vmap(lambda k, p: self._draw_with(k, p)[1], in_axes=(0, None)))

    @classmethod
    def padded(cls, configs: list) -> list:
        """`configs` of cells of one program with common shapes: where their scenes' obstacle rows,
        observed parameters, target regions, horizons or clearance slots differ, every `pad_*` field
        set to the largest of them (unchanged where they agree)."""
        shapes = [_shapes(c) for c in configs]
        if len(set(shapes)) == 1:
            return list(configs)
        top = [max(s[i] for s in shapes) for i in range(len(PADS))]
        return [dataclasses.replace(c, **dict(zip(PADS, (*top[:5], bool(top[5])), strict=True))) for c in configs]

    def encode(self, name: str, value: Any) -> Any:
        """A traceable field's value as data: a scene as its `SceneArrays` in this env's shapes."""
        if name == "scene":
            if value not in self._arrays:
                self._arrays[value] = scenes.load(value).arrays(self._counts, self._variables)
            return self._arrays[value]
        return super().encode(name, value)

    @property
    def shapes(self) -> tuple:
        """What fixes this env's array shapes beyond its config's non-traceable fields."""
        return (self._counts, self._variables, self._clearance_slot, self._bound, self._draws)

    @property
    def _speed(self) -> jax.Array:
        return jnp.asarray(self.config.max_speed * panda.VEL_LIMIT, jnp.float32)

    @property
    def observation_size(self) -> int:
        return 30 + self._variables + (collision.NUM_FRAMES if self._clearance_slot else 0)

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
        return self.config.max_steps  # traced in a program of several horizons

    @property
    def episode_bound(self) -> int:
        return self._bound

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
        return self._draw_from(key, self._draw_values())

    def _draw_values(self) -> dict:
        """The traceable values a draw reads (arguments of the jitted draw, never read inside it)."""
        scene = self.config.scene
        scene = self.encode("scene", scene) if isinstance(scene, str) else scene
        return {"target_range": jnp.asarray(self.config.target_range, jnp.float32), "scene": scene}

    def _draw_with(self, key: jax.Array, values: dict) -> tuple[dict, jax.Array]:
        cfg, scene = self.config, values["scene"]
        key_obstacles, key_target = jax.random.split(key)
        obstacles, variables = scenes.sample_arrays(scene, key_obstacles)
        tries, draws = self._tries, self._draws
        # candidate j from its own key: the first candidates are the same however many are drawn
        uniform = lambda j: jax.random.uniform(jax.random.fold_in(key_target, j), (7,), minval=-1.0, maxval=1.0)  # noqa: E731
        offsets = jax.vmap(uniform)(jnp.arange(draws))
        q_goal = jnp.clip(panda.HOME + offsets * values["target_range"], panda.Q_MIN, panda.Q_MAX).astype(jnp.float32)
        targets = jax.vmap(lambda q: panda.gripper_pose(q).pos)(q_goal)
        low, high = jnp.asarray(scene.target_low), jnp.asarray(scene.target_high)
        inside = jnp.all((targets >= low) & (targets <= high), axis=-1)  # no region: bounds of +-inf
        # a scene with a region draws target_tries candidates, one without only the first `tries`
        inside &= jnp.arange(draws) < jnp.where(scene.region, cfg.target_tries, tries)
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
        values = self._draw_values()
        fraction = float(jnp.mean(self._draws_ok(keys, values)))
        if fraction == 0.0:
            cfg = self.config
            region = " inside its target region" if bool(values["scene"].region) else ""
            name = repr(cfg.scene) if isinstance(cfg.scene, str) else "of this cell"
            raise ValueError(
                f"scene {name} is unsatisfiable: none of {self.SATISFIABLE_DRAWS} draws of "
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
        near, clearance = collision.nearest(data.qpos, info["obstacles"], cfg.self_collision)
        collided = clearance < 0.0
        success = (distance <= cfg.distance_threshold) & ~collided
        if isinstance(cfg.reward, str):
            boost = {"const": 0.0, "joint": jd, "cartes": cd, "orient": oc}[cfg.reward]
        else:  # traced: the index of the reward in REWARDS
            boost = jnp.stack([jnp.zeros_like(jd), jd, cd, oc])[cfg.reward]
        reward = jnp.where(success, cfg.boost - boost, -cfg.step_penalty)
        reward = reward + jnp.where(collided, cfg.collision_reward, 0.0)
        reward = reward + cfg.shaping * (jnp.linalg.norm(info["target"] - info["gripper_pos"]) - distance)
        reward = reward - cfg.clearance_cost * jnp.clip(1.0 - near / cfg.clearance_margin, 0.0, 1.0)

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
        if self._clearance_slot:
            on = self.config.clearance_obs  # a bool, or traced in a program of rows with and without it
            if on is False:
                parts.append(jnp.zeros(collision.NUM_FRAMES))
            else:
                clearances = jnp.minimum(collision.frame_clearances(data.qpos, info["obstacles"]), 1.0)
                parts.append(clearances if on is True else jnp.where(on, clearances, 0.0))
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
