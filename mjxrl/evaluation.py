"""Evaluating a trained run by its env's protocol (`Settings` sets the sizes): the library of
`python -m mjxrl.evaluate` and of `reproduce`; it prints nothing.

    from mjxrl import evaluation, runtime
    runtime.configure()
    result = evaluation.evaluate_run("outputs/DATE/TIME", evaluation.Settings(n_configs=50, repeats=2))
    result["rho_find"], result["smoothness"]["rho_joint"]

The protocol is the one registered with the run's env (`mjxrl.registry`):
- Panda envs, the thesis' (`envs/panda/evaluation.py`): rho_find over n_configs configurations x
  repeats runs, rho_collide over safety_configs configurations; with planners=..., the smoothness
  rho_joint and rho_cartesian against our batched planners on the same configurations
  (`mjxrl/smoothness.py`);
- omni_primitive, the navigation paper's (`envs/omni/evaluation.py`): runs episodes of every
  primitive, mean final distance (cm) and angle (deg) errors and successes / runs;
- any other env: runs episodes, the means of their metrics.
Configurations come from the fixed seed (default: the run's eval_seed), so every algorithm and every
planner sees the same ones.
"""

import dataclasses
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from mjxrl import program, runs, smoothness, video
from mjxrl.errors import UsageError
from mjxrl.progress import Rates
from mjxrl.registry import ENVS
from planners.sampling import PLANNERS, PlannerConfig, batches
from robots.omni import PRIMITIVES


@dataclasses.dataclass(frozen=True)
class Settings:
    """What an evaluation does besides the run it evaluates: its protocol's sizes, the planners of the
    smoothness comparison, videos (`python -m mjxrl.evaluate` takes them as its keys)."""

    seed: int | None = None  # configurations and start offsets (default: the run's eval_seed)
    seed_index: int = 0  # which seed of a seeds=K run
    n_configs: int = 500  # Panda: configurations of rho_find (thesis: 500)
    repeats: int = 10  # Panda: runs of each configuration (thesis: 10)
    safety_configs: int = 1000  # Panda: configurations of rho_collide, one run each (thesis: 1000)
    planners: tuple[str, ...] = ("rrt", "prm")  # Panda: smoothness against these (rrt, rrtc, prm, lazyprm; none)
    runs: int = 100  # omni_primitive: runs a primitive; other envs: episodes
    batch: int = 5000  # episodes per compiled call
    video: bool = False  # render video_episodes GIFs into DIR/videos/
    video_episodes: int = 2
    plan_memory_gb: float | None = None  # GB a planning call may use (default: 4 on a CPU, half a GPU's memory)

    def __post_init__(self):
        for name in ("n_configs", "repeats", "safety_configs", "batch", "runs", "video_episodes"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.plan_memory_gb is not None and not self.plan_memory_gb > 0:
            raise ValueError(f"plan_memory_gb must be > 0 (GB), got {self.plan_memory_gb}")
        unknown = [p for p in self.planners if p not in PLANNERS]
        if unknown:
            raise ValueError(f"planners must be 'none' or some of {', '.join(PLANNERS)}, got {unknown[0]!r}")


def stages(args: Settings, env_name: str) -> list[tuple[str, int]]:
    """The stages an evaluation of a run of `env_name` goes through, with their units (episodes,
    planning problems): the names its progress lines and `mjxrl.progress.Rates` use."""
    entry = ENVS.get(env_name)
    if entry.evaluation.name == "safety":
        out = [("rho_find episodes", args.n_configs * args.repeats), ("rho_collide episodes", args.safety_configs)]
        if entry.problems is not None:
            out += [(f"{p} planning", args.n_configs) for p in args.planners]
        return out
    if entry.evaluation.name == "primitives":
        return [("primitive episodes", args.runs * len(PRIMITIVES))]  # every primitive (an env's default)
    return [("episodes", args.runs)]


def describe(args: Settings, env_name: str, said: str | None = None) -> str:
    """What an evaluation of a run of `env_name` will do and roughly what it costs, said before it starts
    (it can take minutes): its work, the time `said` (`mjxrl.progress.Rates.forecast`), the memory."""
    entry = ENVS.get(env_name)
    if entry.evaluation.name == "safety":
        work = f"{args.n_configs} configurations x {args.repeats} runs (rho_find), {args.safety_configs} (rho_collide)"
        if args.planners and entry.problems is not None:
            work += f", {', '.join(args.planners)} on the {args.n_configs} configurations (smoothness)"
    elif entry.evaluation.name == "primitives":
        work = f"{args.runs} runs of each primitive"
    else:
        work = f"{args.runs} episodes"
    work += f", in batches of {args.batch}"
    cost = said if said is not None else Rates().forecast(stages(args, env_name))[0]
    if args.planners and entry.problems is not None:
        budget = batches.budget_bytes(args.plan_memory_gb) / batches.GIB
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
    settings = dataclasses.replace(settings, seed=loaded.cfg.run.eval_seed if settings.seed is None else settings.seed)
    act = loaded.act()
    result = _head(run_dir, loaded, entry, settings) | entry.evaluation.evaluate(loaded.env, act, settings, progress)
    return _finish(result, loaded, entry, settings, act, planner, progress, plans, tick)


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
        settings = dataclasses.replace(args, seed=seeds.pop() if args.seed is None else args.seed)
        _, values = program.cell_values(env, [r.cfg.env for r in group])
        states = jax.tree.map(lambda *xs: jnp.stack(xs), *[r.state for r in group])
        lanes = entry.evaluation.evaluate_lanes(env, group[0].learner.policy, states, values, settings, progress)
        share = (time.perf_counter() - tick) / len(group)
        for i, run, figures in zip(index, group, lanes, strict=True):
            result = _head(run_dirs[i], run, entry, settings) | figures
            start = time.perf_counter() - share  # the lane's share of the evaluation, then its own smoothness
            out[i] = _finish(result, run, entry, settings, run.act(), planner, progress, plans, start)
    return out


def _head(run_dir: Path, run, entry, settings) -> dict:
    return {
        "protocol": entry.evaluation.name,
        "run": str(run_dir),
        "env": run.cfg.env_name,
        "algo": run.cfg.algo_name,
        "env_steps": run.env_steps,
        "seed": settings.seed,
    }


def _finish(result: dict, run, entry, settings, act, planner, progress, plans, tick: float) -> dict:
    """`result` with the smoothness (where it applies), the videos and the seconds since `tick`."""
    env = run.env
    if settings.planners and entry.problems is not None:
        cfg = dataclasses.replace(planner or PlannerConfig(), distance_threshold=env.config.distance_threshold)
        result["smoothness"] = smoothness.compare(
            env, entry.problems, result, settings.planners, cfg, settings.seed, progress, plans, settings.plan_memory_gb
        )
    if settings.video:
        starts = entry.evaluation.video_starts(env, settings, settings.video_episodes)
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
