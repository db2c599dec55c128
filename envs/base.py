"""The env protocol: what mjxrl's generic code (training, evaluation, videos, export) relies on.

An env is a brax `Env` (`reset(rng) -> State`, `step(state, action) -> State`, `observation_size`,
`action_size`) built on `Task`, which owns the episode's bookkeeping for every env alike:

- the time limit: an episode ends after `episode_length` steps (`info["truncation"]` = 1 then, so
  agents bootstrap from the true next observation), unless the task declares `horizon_terminal`:
  a task that observes its time left and is judged at the horizon (the omni primitives) ends there
  as a termination, for the state after the last step has no future to bootstrap from (its value,
  never trained, would otherwise feed back into the targets);
- the return and the step count, kept in `info["episode_return"]` and `info["episode_steps"]`
  (reset with the episode) and copied into `metrics["return"]`, `metrics["steps"]`;
- the NaN guard: a step whose observation or reward is not finite ends the episode as truncated, pays
  no reward and keeps the previous observation, info and metrics (its physics state is never used
  again: auto-reset replaces it).

A task supplies `task_reset(rng)` and `task_step(state, action)`: the task's own state, observation
and reward, `done` = its own termination (success, collision; not the time limit) and its metrics.
It may read `state.info["episode_steps"]` (steps taken before this one). On a step with `done`, the
task's metrics hold the finished episode's values; `episode_metrics` names those that training logs
(their mean over the episodes that ended; every metric when it is None).

Optional, with defaults here: `action_scale` (physical units of an action of 1, for export),
`check_satisfiable()` (refuse at build time a configuration whose problems cannot be drawn),
`render_model()` / `markers(info)` / `camera(info)` (videos). An evaluation protocol and planning
problems are registered with the env (`mjxrl.registry.ENVS.register`), not asked for by `hasattr`.
"""

import copy
import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State
from mujoco import mjx


class Marker(NamedTuple):
    """A geom drawn into a video frame: MuJoCo geom `kind` (box, sphere, capsule, cylinder), its size
    (MuJoCo's convention), centre `pos` or, for a capsule, `fromto` (6), and colour."""

    kind: str
    size: tuple
    rgba: tuple
    pos: tuple = (0.0, 0.0, 0.0)
    fromto: tuple | None = None


class Camera(NamedTuple):
    lookat: tuple = (0.0, 0.0, 0.3)
    distance: float = 2.0
    azimuth: float = 140.0
    elevation: float = -25.0


class Values:
    """A config that reads some of its fields from `values` (arrays; tracers inside a sweep's program)."""

    def __init__(self, config: Any, values: dict):
        self._config, self._values = config, dict(values)

    def __getattr__(self, name: str) -> Any:
        values = self.__dict__["_values"]
        return values[name] if name in values else getattr(self.__dict__["_config"], name)


class Task(Env):
    """Base of every mjxrl env: the protocol above; subclasses implement the `task_*` methods."""

    episode_metrics: tuple[str, ...] | None = None
    # Config fields that cells of one compiled sweep may set apart (`with_values`): the task uses them
    # only in array arithmetic, never for a shape or in Python control flow. A field of strings names its
    # choices in `choices` and is traced as the index of its value.
    traceable: tuple[str, ...] = ()
    choices: dict[str, tuple[str, ...]] = {}
    # Config fields that fix array shapes a program's cells must share (`padded` sets them alike);
    # cells that differ only in them and in traceable fields are grouped into one program.
    shape_fields: tuple[str, ...] = ()
    # Config fields that shape the reward only, never a configuration (a problem, a start, the physics):
    # cells apart only in these solve the same planning problems (`mjxrl.smoothness` shares their plans).
    reward_only: tuple[str, ...] = ()

    @classmethod
    def padded(cls, configs: list) -> list:
        """`configs` (of the cells of one program) with their `shape_fields` set to common values."""
        return list(configs)

    def encode(self, name: str, value: Any) -> Any:
        """`value` of the traceable field `name` as data: a number (a choice as its index) or a
        pytree of arrays (the Panda's scene)."""
        return self.choices[name].index(value) if name in self.choices else value

    def with_values(self, values: dict) -> "Task":
        """A copy of this env whose config reads the traceable fields in `values` (encoded, arrays)."""
        unknown = sorted(set(values) - set(self.traceable))
        if unknown:
            raise ValueError(f"{type(self).__name__} cannot trace {', '.join(unknown)}; traceable: {self.traceable}")
        env = copy.copy(self)
        env.config = Values(self.config, values)
        return env

    horizon_terminal = False  # the time limit is part of the task (see the module's docstring)

    def setup_mjx(self, mj_model, sim_dt: float, ctrl_dt: float, physics) -> None:
        """The MJX plumbing every MJX task shares, made in its `__init__`: `mj_model` on this process'
        first local device (`self.sys`), the empty data (`self._data0`), the physics substeps of a
        control period (`self._substeps`), and `physics` (a method stepping one control period, reading
        the model and its arguments alone) jitted once as `self._physics`. Every program of a process
        that steps the env (a training chunk, the evaluations, a planner's check) then reuses one trace
        of MJX's step, and `with_values` copies share it. Such a jitted piece takes a traceable field as
        an argument, never reads it from `self.config`: it would capture the first caller's tracer."""
        self.mj_model = mj_model
        here = jax.local_devices()[0]  # MJX's default is jax.devices()[0], process 0's device
        self.sys = mjx.put_model(mj_model, device=here)
        self._data0 = mjx.make_data(mj_model, device=here)
        self._substeps = int(round(ctrl_dt / sim_dt))
        self._physics = jax.jit(physics)

    # -- what a task implements ------------------------------------------------------------------
    @property
    def episode_length(self) -> int:
        raise NotImplementedError

    def task_reset(self, rng: jax.Array) -> State:
        raise NotImplementedError

    def task_step(self, state: State, action: jax.Array) -> State:
        raise NotImplementedError

    # -- optional, with defaults -----------------------------------------------------------------
    @property
    def episode_bound(self) -> int:
        """The static number of steps an evaluation rolls (`episode_length` may be traced)."""
        return self.episode_length

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def action_scale(self) -> Any:
        return [1.0] * self.action_size

    def render_model(self):
        """The `mujoco.MjModel` a video draws (default: the physics model, `self.mj_model`)."""
        return self.mj_model

    def markers(self, info: dict) -> list[Marker]:
        """Geoms drawn into every frame of an episode (targets, obstacles, goals) from its `info`."""
        return []

    def camera(self, info: dict) -> Camera:
        return Camera()

    def check_satisfiable(self) -> float:
        """The fraction of drawn problems that satisfy the task (1.0 here); a task whose problems are
        drawn until one satisfies it raises a one-line ValueError when none can (`mjxrl.runs.build`
        calls this before anything runs)."""
        return 1.0

    def caption(self, metrics: dict) -> str:
        """One line under a video: the episode's outcome from its final metrics (floats)."""
        ok = "success" if metrics.get("success", 0) > 0 else "no success"
        return f"{ok}   return {metrics.get('return', 0.0):.2f}, {int(metrics.get('steps', 0))} steps"

    # -- the bookkeeping, the same for every env -------------------------------------------------
    def reset(self, rng: jax.Array) -> State:
        return self.begin(self.task_reset(rng))

    def begin(self, state: State) -> State:
        """A task's fresh episode state with the bookkeeping added (tasks' own `reset_to` end with this)."""
        zero = jnp.zeros(())
        info = {**state.info, "episode_steps": zero, "episode_return": zero, "truncation": zero}
        metrics = {**state.metrics, "return": zero, "steps": zero}
        return state.replace(reward=zero, done=zero, info=info, metrics=metrics)

    def step(self, state: State, action: jax.Array) -> State:
        new = self.task_step(state, action)
        steps = state.info["episode_steps"] + 1
        broken = ~(jnp.all(jnp.isfinite(new.obs)) & jnp.isfinite(new.reward))
        reward = jnp.where(broken, 0.0, new.reward)
        horizon = steps >= self.episode_length
        terminal = ((new.done > 0) | (horizon & self.horizon_terminal)) & ~broken
        done = terminal | horizon | broken
        episode_return = state.info["episode_return"] + reward
        fresh = (new.obs, {**state.info, **new.info}, {**state.metrics, **new.metrics})
        old = (
            state.obs,
            {k: state.info.get(k, v) for k, v in fresh[1].items()},
            {k: state.metrics.get(k, v) for k, v in fresh[2].items()},
        )
        obs, info, metrics = jax.tree.map(lambda o, f: jnp.where(broken, o, f), old, fresh)
        info = {
            **info,
            "episode_steps": steps,
            "episode_return": episode_return,
            "truncation": (done & ~terminal).astype(jnp.float32),
        }
        metrics = {**metrics, "return": episode_return, "steps": steps}
        return new.replace(obs=obs, reward=reward, done=done.astype(jnp.float32), metrics=metrics, info=info)


class Protocol(NamedTuple):
    """An env's evaluation protocol, registered with it (`mjxrl.registry.ENVS.register(evaluation=)`):
    everything the app knows of it is declared here (the app compares no protocol's name).

    name:         what results and tables call it ("safety", "primitives", "episodes").
    sizes:        a frozen dataclass of its own sizes, defaults the paper's (the `protocol.*` keys of
                  `python -m mjxrl.evaluate`, the `protocol:` mapping of a table file).
    evaluate:     (env, act, sizes, seed, progress) -> dict of JSON figures; `act(obs [B, D]) -> [B, A]`
                  is the deterministic policy, `seed` draws its configurations, `progress(stage, done,
                  total)` a callback for long work (may be None): done 0 before a stage's first batch,
                  then after each.
    video_starts: (env, sizes, seed, k) -> a batched State of `k` episodes to render.
    stages:       (env config, sizes) -> [(stage, units)]: the stages `evaluate` reports, sized before
                  anything is built (the forecast a command says before it starts).
    priors:       {stage: (fixed seconds, seconds a unit)} on a 2-core CPU, the forecast before a first run.
    work:         (env config, sizes) -> what an evaluation will do, in words.
    summary:      (result) -> the one line of figures `evaluate` ends with.
    evaluate_lanes: optional, (env, policy, states, values, sizes, seed, progress) -> one `evaluate`
                  dict per lane: the cells of one program at once, `policy(state, obs)` with `states`
                  and the traced `values` stacked over the lanes (`mjxrl.evaluation.evaluate_runs`).
    planning_problems: optional, (sizes) -> how many configurations the smoothness' planners solve,
                  for an env that registers planning problems (the Panda's: its rho_find configurations).
    The markdown of its results and the papers' figures beside them are the app's half, registered
    under the same name (`mjxrl.registry.REPORTS`).
    """

    name: str
    sizes: type
    evaluate: Any
    video_starts: Any
    stages: Any
    priors: dict
    work: Any
    summary: Any
    evaluate_lanes: Any = None
    planning_problems: Any = None


def check_sizes(sizes: Any) -> None:
    """Every int field of a protocol's `sizes` > 0, or one line naming it."""
    for f in dataclasses.fields(sizes):
        value = getattr(sizes, f.name)
        if isinstance(value, int) and not isinstance(value, bool) and value <= 0:
            raise ValueError(f"protocol.{f.name} must be > 0, got {value}")
