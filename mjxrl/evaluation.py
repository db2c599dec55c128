"""Evaluating a trained run by its env's protocol (`Settings` sets what it does): the library of
`python -m mjxrl.evaluate` and of `reproduce`; it prints nothing.

    from mjxrl import evaluation, runtime
    runtime.configure()
    sizes = evaluation.protocol("panda").sizes(n_configs=50, repeats=2)  # the run's env's protocol
    result = evaluation.evaluate_run("outputs/DATE/TIME", evaluation.Settings(protocol=sizes))
    result["rho_find"], result["smoothness"]["rho_joint"]

The protocol is the one registered with the run's env (`mjxrl.registry`):
- Panda envs, the thesis' (`envs/panda/evaluation.py`, "safety"): rho_find over n_configs
  configurations x repeats runs, rho_collide over safety_configs configurations; with planners=..., the smoothness
  rho_joint and rho_cartesian against our batched planners on the same configurations
  (`mjxrl/smoothness.py`);
- omni_primitive, the navigation paper's (`envs/omni/evaluation.py`, "primitives"): runs episodes of every
  primitive, mean final distance (cm) and angle (deg) errors and successes / runs;
- any other env (`envs/episodes.py`, "episodes"): runs episodes, the means of their metrics.
A protocol declares what the app needs of it (`envs.base.Protocol`: its sizes, stages and their CPU
priors, its work and summary lines); its markdown and the papers' figures beside it are registered
under its name (`mjxrl.registry.REPORTS`).
Configurations come from the fixed seed (default: the run's eval_seed), so every algorithm and every
planner sees the same ones.
"""

import dataclasses
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp

from envs.base import Protocol
from mjxrl import program, runs, smoothness, video
from mjxrl.errors import UsageError
from mjxrl.progress import PLANNING_PRIORS, Rates
from mjxrl.registry import ENVS
from planners.sampling import PLANNERS, PlannerConfig, batches


@dataclasses.dataclass(frozen=True)
class Settings:
    """What an evaluation does besides the run it evaluates: the protocol's sizes, the planners of the
    smoothness comparison, videos (`python -m mjxrl.evaluate` takes them as its keys, the sizes as its
    `protocol.*` section)."""

    seed: int | None = None  # configurations and start offsets (default: the run's eval_seed)
    seed_index: int = 0  # which seed of a seeds=K run
    # the sizes of the run's env's protocol, an instance of its `Protocol.sizes` dataclass (None: its
    # defaults, the papers'), e.g. `panda_evaluation.Sizes(n_configs=50, repeats=2)`
    protocol: Any = dataclasses.field(default=None, metadata={"section": True})  # the command's protocol.* keys
    # smoothness against these where the env has planning problems (rrt, rrtc, prm, lazyprm; none)
    planners: tuple[str, ...] = ("rrt", "prm")
    video: bool = False  # render video_episodes GIFs into DIR/videos/
    video_episodes: int = 2
    plan_memory_gb: float | None = None  # GB a planning call may use (default: 4 on a CPU, half a GPU's memory)

    def __post_init__(self):
        if self.video_episodes <= 0:
            raise ValueError(f"video_episodes must be > 0, got {self.video_episodes}")
        if self.plan_memory_gb is not None and not self.plan_memory_gb > 0:
            raise ValueError(f"plan_memory_gb must be > 0 (GB), got {self.plan_memory_gb}")
        unknown = [p for p in self.planners if p not in PLANNERS]
        if unknown:
            raise ValueError(f"planners must be 'none' or some of {', '.join(PLANNERS)}, got {unknown[0]!r}")


def protocol(env_name: str) -> Protocol:
    """The evaluation protocol registered with the env `env_name`."""
    return ENVS.get(env_name).evaluation


def protocols() -> list[tuple[Protocol, list[str]]]:
    """Every registered protocol with the envs it evaluates."""
    out: dict = {}
    for name in ENVS.names():
        kind = ENVS.get(name).evaluation
        out.setdefault(kind.name, (kind, []))[1].append(name)
    return list(out.values())


def sizes(settings: Settings, env_name: str) -> Any:
    """The protocol sizes `settings` gives for a run of `env_name`: its own, or its protocol's defaults."""
    kind = protocol(env_name)
    if settings.protocol is None:
        return kind.sizes()
    if not isinstance(settings.protocol, kind.sizes):
        given = type(settings.protocol)
        raise ValueError(
            f"the {kind.name} protocol of env {env_name} takes {kind.sizes.__module__}.{kind.sizes.__name__} "
            f"sizes, not {given.__module__}.{given.__name__}"
        )
    return settings.protocol


def _planned(settings: Settings, env_name: str) -> tuple[tuple[str, ...], int]:
    """(the smoothness' planners, the configurations they solve) of a run of `env_name`; none where the
    env registers no planning problems or its protocol solves none."""
    count = protocol(env_name).planning_problems
    if ENVS.get(env_name).problems is None or count is None:
        return (), 0
    return settings.planners, count(sizes(settings, env_name))


def stages(settings: Settings, env_name: str, env_config: Any = None) -> list[tuple[str, int]]:
    """The stages an evaluation of a run of `env_name` (its env config `env_config`, default the env's
    defaults) goes through, with their units (episodes, planning problems): the names its progress
    lines and `mjxrl.progress.Rates` use, from the protocol and the smoothness' planners."""
    config = env_config if env_config is not None else ENVS.get(env_name).config()
    own = sizes(settings, env_name)
    planned, problems = _planned(settings, env_name)
    return [*protocol(env_name).stages(config, own), *[(f"{p} planning", problems) for p in planned]]


def priors(env_name: str) -> dict:
    """{stage: (fixed seconds, seconds a unit)} on a 2-core CPU for the stages of `stages`."""
    return {**protocol(env_name).priors, **PLANNING_PRIORS}


def describe(settings: Settings, env_name: str, said: str | None = None, env_config: Any = None) -> str:
    """What an evaluation of a run of `env_name` will do and roughly what it costs, said before it starts
    (it can take minutes): its work, the time `said` (`mjxrl.progress.Rates.forecast`), the memory."""
    config = env_config if env_config is not None else ENVS.get(env_name).config()
    own = sizes(settings, env_name)
    work = protocol(env_name).work(config, own)
    planned, problems = _planned(settings, env_name)
    if planned:
        work += f", {', '.join(planned)} on the {problems} configurations (smoothness)"
    cost = said if said is not None else Rates().forecast(stages(settings, env_name, config), priors(env_name))[0]
    if planned:
        budget = batches.budget_bytes(settings.plan_memory_gb) / batches.GIB
        cost += f"; planning in calls of at most {budget:.0f} GB (plan_memory_gb), the process's peak a few GB above"
    return f"{work}; {cost}"


def evaluate_run(
    run: Path | str,
    settings: Settings | None = None,
    planner: PlannerConfig | None = None,
    progress=None,
    plans: Path | None = None,
) -> dict:
    """The evaluation of the run in the directory `run` by its env's protocol (and smoothness, where it
    applies), at `settings` (default `Settings()`, the papers' sizes). `progress(stage, done, total)` is
    called as batches end (`stages` names them); `plans`: a directory where the planners' paths are
    kept and looked up (`smoothness.compare`)."""
    tick = time.perf_counter()
    run_dir, settings = Path(run), settings or Settings()
    loaded = runs.load(run_dir, settings.seed_index)
    entry = ENVS.get(loaded.cfg.env_name)
    own = sizes(settings, loaded.cfg.env_name)
    seed = loaded.cfg.run.eval_seed if settings.seed is None else settings.seed
    act = loaded.act()
    result = _head(run_dir, loaded, entry, seed) | entry.evaluation.evaluate(loaded.env, act, own, seed, progress)
    return _finish(result, loaded, entry, settings, own, seed, act, planner, progress, plans, tick)


def evaluate_runs(
    run_dirs: list[Path], args: Settings, planner: PlannerConfig | None = None, progress=None, plans=None
) -> list[dict]:
    """`evaluate_run` of every run in `run_dirs`, the runs that trained as one program
    (`mjxrl.program.plan`) evaluated as the lanes of one compiled call where their protocol can
    (`Protocol.evaluate_lanes`): the same figures, one compilation and one pass for all of them."""
    loaded = [runs.load(d, args.seed_index) for d in run_dirs]
    out: list[dict | None] = [None] * len(loaded)
    for index in program.plan([r.cfg for r in loaded]):
        group = [loaded[i] for i in index]
        entry = ENVS.get(group[0].cfg.env_name)
        seeds = {r.cfg.run.eval_seed for r in group}
        if len(group) == 1 or entry.evaluation.evaluate_lanes is None or (args.seed is None and len(seeds) > 1):
            for i in index:
                out[i] = evaluate_run(run_dirs[i], args, planner, progress, plans)
            continue
        tick = time.perf_counter()
        env = group[0].env
        own, seed = sizes(args, group[0].cfg.env_name), seeds.pop() if args.seed is None else args.seed
        _, values = program.cell_values(env, [r.cfg.env for r in group])
        states = jax.tree.map(lambda *xs: jnp.stack(xs), *[r.state for r in group])
        lanes = entry.evaluation.evaluate_lanes(env, group[0].learner.policy, states, values, own, seed, progress)
        share = (time.perf_counter() - tick) / len(group)
        for i, run, figures in zip(index, group, lanes, strict=True):
            result = _head(run_dirs[i], run, entry, seed) | figures
            start = time.perf_counter() - share  # the lane's share of the evaluation, then its own smoothness
            out[i] = _finish(result, run, entry, args, own, seed, run.act(), planner, progress, plans, start)
    return out


def _head(run_dir: Path, run, entry, seed: int) -> dict:
    return {
        "protocol": entry.evaluation.name,
        "run": str(run_dir),
        "env": run.cfg.env_name,
        "algo": run.cfg.algo_name,
        "env_steps": run.env_steps,
        "seed": seed,
    }


def _finish(result: dict, run, entry, settings, own, seed, act, planner, progress, plans, tick: float) -> dict:
    """`result` with the smoothness (where it applies), the videos and the seconds since `tick`."""
    env = run.env
    if settings.planners and entry.problems is not None:
        cfg = dataclasses.replace(planner or PlannerConfig(), distance_threshold=env.config.distance_threshold)
        result["smoothness"] = smoothness.compare(
            env, entry.problems, result, settings.planners, cfg, seed, progress, plans, settings.plan_memory_gb
        )
    if settings.video:
        starts = entry.evaluation.video_starts(env, own, seed, settings.video_episodes)
        result["videos"] = _videos(run, act, starts, runs.RunDir(result["run"]).videos)
    result["seconds"] = round(time.perf_counter() - tick, 2)
    return result


def check_video() -> None:
    """Before an evaluation with video=true: a renderer can be made here, or one line saying what to set."""
    try:
        video.check_renderer()
    except Exception as e:  # noqa: BLE001 (no OpenGL context, a missing library: the same advice)
        raise _no_renderer(e) from None


def _no_renderer(e: Exception) -> UsageError:
    first = str(e).splitlines()[0] if str(e) else ""
    return UsageError(
        f"video=true could not render ({type(e).__name__}: {first}); "
        "set MUJOCO_GL=egl (or osmesa) with the system's OpenGL libraries"
    )


def _videos(run, act, starts, out_dir: Path) -> list[str]:
    try:
        return video.episodes_gifs(run.env, act, starts, out_dir)
    except Exception as e:  # no OpenGL context: one line saying what to set (nothing is written)
        raise _no_renderer(e) from None
