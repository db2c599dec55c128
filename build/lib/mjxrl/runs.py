"""A run directory, and the one way to build, start, resume and load a training run.

`python -m mjxrl.train` writes into `run_dir=DIR`:

    config.yaml          the resolved configuration (`Config.to_dict`)
    metrics.csv          one row per training chunk (tensorboard/ holds the same scalars)
    checkpoints/         orbax checkpoints of the whole training state
    train_eval.json      the deterministic policy and a uniform random one on the same episodes, at the end
    learning_curves.png  return and success against env steps and wall time
    report.md            the run's page
and `python -m mjxrl.evaluate run=DIR` adds `evaluation.json` / `evaluation.md` (the env's evaluation
protocol) and `videos/`; `python -m mjxrl.export run=DIR` adds `export/`. Every command and library
function that reads a run goes through `load` here.
"""

import dataclasses
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from mjxrl import cli, config
from mjxrl.checkpoint import Checkpointer
from mjxrl.cli import UsageError
from mjxrl.registry import ALGOS, ENVS


@dataclasses.dataclass(frozen=True)
class RunDir:
    """The paths of one run directory."""

    path: Path

    def __post_init__(self):
        object.__setattr__(self, "path", Path(self.path))

    config = property(lambda self: self.path / "config.yaml")
    metrics = property(lambda self: self.path / "metrics.csv")
    tensorboard = property(lambda self: self.path / "tensorboard")
    checkpoints = property(lambda self: self.path / "checkpoints")
    train_eval = property(lambda self: self.path / "train_eval.json")
    curves = property(lambda self: self.path / "learning_curves.png")
    report = property(lambda self: self.path / "report.md")
    evaluation = property(lambda self: self.path / "evaluation.json")
    evaluation_md = property(lambda self: self.path / "evaluation.md")
    videos = property(lambda self: self.path / "videos")
    export = property(lambda self: self.path / "export")


def build(cfg: config.Config, check: bool = True):
    """The environment and the learner a config describes; with `check` (before training), a
    configuration whose problems cannot be drawn is refused (`Task.check_satisfiable`)."""
    env = ENVS.get(cfg.env_name).factory(cfg.env)
    try:
        if check:
            env.check_satisfiable()
    except ValueError as e:
        raise UsageError(f"env={cfg.env_name}: {e}") from None
    try:
        learner = ALGOS.get(cfg.algo_name).factory(cfg.algo, env, network=cfg.run.network)
    except ValueError as e:
        raise UsageError(str(e)) from None
    return env, learner


def commit(tree):
    """`tree` committed to this process' first local device. A fresh state's arrays are uncommitted
    and a restored one's committed; XLA writes that into the program, so without this a resumed run
    misses the persistent compilation cache and compiles its training chunk and evaluation again."""
    return jax.device_put(tree, jax.local_devices()[0])


def template(learner, seeds: int = 1):
    """The shapes and dtypes of a run's state (of `seeds` seeds side by side); nothing is computed."""
    if seeds == 1:
        return jax.eval_shape(learner.init, jax.random.PRNGKey(0))
    return jax.eval_shape(jax.vmap(learner.init), jnp.stack([jax.random.PRNGKey(j) for j in range(seeds)]))


# Top-level keys that may differ between a run and its continuation; anything else, and any key of the
# algorithm's config that its learner does not declare `resumable`, changes what the saved state
# means (its shapes, or the experiment it belongs to).
RESUMABLE = (
    *("resume", "run_dir", "checkpoint_every", "keep_checkpoints", "devices", "stop_success", "stop_chunks"),
    "preset",  # the name of the defaults the words started from; the values themselves are compared
)
# what a run directory holds once a run has started in it
RUN_FILES = (  # what a run writes into its directory: a new run refuses a directory holding any of them
    "config.yaml",
    "metrics.csv",
    "train_eval.json",
    "checkpoints",
    "tensorboard",
    "learning_curves.png",
    "report.md",
    "evaluation.json",
    "evaluation.md",
)


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def check_resumable(saved: dict, cfg: config.Config, resumable: tuple[str, ...] = ()) -> None:
    """Refuse (one line, the first key that differs) to continue a run saved with `saved` under `cfg`;
    `resumable` names the algorithm's keys that may change. A key the saved config lacks (one added
    since it was written) reads as its default."""
    now, then = _flat(cfg.to_dict()), _flat(saved)
    try:
        then = {**_flat(config.from_saved(saved, Path(cfg.run_dir)).to_dict()), **then}
    except (config.ConfigError, KeyError, TypeError, ValueError):  # not readable as a config: compare as saved
        pass
    free = (*RESUMABLE, *(f"algo.{k}" for k in resumable))
    for key in dict.fromkeys([*then, *now]):
        if key in free:
            continue
        if now.get(key) != then.get(key):
            raise UsageError(
                f"cannot resume {cfg.run_dir}: it was trained with {key}={then.get(key)!r}, not {now.get(key)!r}; "
                f"only {', '.join(k for k in free if '.' in k) or 'the run settings'} may change on resume"
            )


def checkpoint_steps(directory: Path) -> list[int]:
    """The env steps of the complete checkpoints in `directory` (orbax names each by its step; a save
    in progress carries a temporary suffix), without opening any."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    return sorted(int(p.name) for p in directory.iterdir() if p.is_dir() and p.name.isdigit())


START_FILES = ("config.yaml", "checkpoints", "tensorboard", "metrics.csv")  # a run's, before its first checkpoint


def interrupted_start(where: RunDir) -> bool:
    """Whether `where` holds only what a run writes before its first checkpoint (one stopped while it
    compiled, say): none but `START_FILES`, no checkpoint, no row of metrics."""
    if not where.path.is_dir():
        return False
    names = {p.name for p in where.path.iterdir()}
    if not names or not names <= set(START_FILES) or checkpoint_steps(where.checkpoints):
        return False
    return not where.metrics.is_file() or len(where.metrics.read_text().strip().splitlines()) <= 1


def nearest_runs(path: Path, most: int = 3) -> list[str]:
    """Up to `most` run directories (holding a config.yaml) near `path`, the likeliest first: those under
    its nearest existing folder, two levels deep at most (what a mistyped date or time was meant as)."""
    import difflib

    folder = Path(path).parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    found, frontier = [], [folder]
    for _ in range(3):
        below = []
        for d in frontier:
            try:
                below += sorted(p for p in d.iterdir() if p.is_dir())[:200]
            except OSError:
                continue
        found += [str(d) for d in below if (d / "config.yaml").is_file()]
        frontier = below
    return difflib.get_close_matches(str(path), found, n=most, cutoff=0.0)


def check_start(cfg: config.Config, start_missing: bool = False) -> None:
    """What a directory allows before anything is read or written: a new run needs a directory that
    holds no run; `resume=true` needs checkpoints (or an empty directory, where the run simply starts;
    a directory that does not exist is refused, a mistyped one, unless `start_missing`); a run stopped
    before its first checkpoint is started again by either."""
    where = RunDir(cfg.run_dir)
    if cfg.run.resume and not where.path.exists() and not start_missing:
        near = nearest_runs(where.path)
        hint = f"; run directories near it: {', '.join(near)}" if near else ""
        raise UsageError(f"resume=true but {cfg.run_dir} does not exist, so there is nothing to resume{hint}")
    if where.path.exists() and not where.path.is_dir():
        raise UsageError(f"run_dir={cfg.run_dir} is a file, not a directory; choose a directory for the run")
    cli.writable(cfg.run_dir, "run_dir", directory=True)  # before the compilation, not at the first save
    if interrupted_start(where):  # stopped before its first checkpoint: the same command starts it again
        return
    steps = checkpoint_steps(where.checkpoints)
    if steps and not cfg.run.resume:
        raise UsageError(
            f"{cfg.run_dir} already holds checkpoints (env steps {', '.join(map(str, steps))}); "
            "pass resume=true to continue that run, or choose another run_dir"
        )
    held = [name for name in RUN_FILES if (where.path / name).exists()]
    if not cfg.run.resume and held:
        raise UsageError(
            f"{cfg.run_dir} already holds a run's files ({', '.join(held)}); choose another run_dir "
            "(nothing is overwritten)"
        )
    if cfg.run.resume and not steps and where.path.exists() and any(where.path.iterdir()):
        raise UsageError(
            f"resume=true but {cfg.run_dir} holds no checkpoint to resume from (is it the run's directory?); "
            "drop resume=true to start a new run there"
        )


def check_saved_config(cfg: config.Config, resumable: tuple[str, ...] = ()) -> None:
    """A resume's configuration against the one its directory was trained with (`check_resumable`)."""
    where = RunDir(cfg.run_dir)
    if cfg.run.resume and where.config.is_file() and checkpoint_steps(where.checkpoints):
        check_resumable(saved_config(where.config), cfg, resumable)


class Run(NamedTuple):
    """A trained run, loaded: its config, env, learner, the state of one seed and its env steps."""

    cfg: config.Config
    env: Any
    learner: Any
    state: Any
    env_steps: int

    def act(self):
        """The deterministic policy `obs [B, obs_dim] -> action [B, act_dim]`, jitted (JAX arrays).

        A `jax.tree_util.Partial` of the jitted policy and this run's state: a program that takes it as
        an argument (the evaluation runners do) reads the weights as inputs rather than constants, so
        every run of the same shapes shares one compiled program (and the persistent cache's copy)."""
        return jax.tree_util.Partial(jax.jit(self.learner.policy), self.state)


def saved_config(path: Path) -> dict:
    """A run's `config.yaml` as a mapping, or one line saying why it cannot be read."""
    try:
        saved = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise UsageError(
            f"{path} is not a readable run config ({first}); was it written by python -m mjxrl.train?"
        ) from None
    if not isinstance(saved, dict):
        raise UsageError(f"{path} is not a run config (a mapping of the run's settings), got {type(saved).__name__}")
    return saved


def read_config(run_dir: Path) -> config.Config:
    path = RunDir(run_dir).config
    if not path.is_file():
        raise UsageError(f"{run_dir} holds no config.yaml; pass the directory of a python -m mjxrl.train run")
    saved = saved_config(path)
    try:
        return config.from_saved(saved, Path(run_dir))
    except UsageError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise UsageError(f"{path} is not a run config this version reads ({type(e).__name__}: {e})") from None


def load(run_dir: Path, seed_index: int = 0) -> Run:
    """The run in `run_dir` at its newest readable checkpoint, one seed of it."""
    run_dir = Path(run_dir)
    cfg = read_config(run_dir)
    if not 0 <= seed_index < cfg.run.seeds:
        raise UsageError(f"seed_index must be in [0, {cfg.run.seeds}), got {seed_index}")
    env, learner = build(cfg, check=False)  # it was checked before it trained
    # read by this process alone: over several processes, each loads the runs it evaluates
    checkpointer = Checkpointer(RunDir(run_dir).checkpoints, keep=cfg.run.keep_checkpoints, create=False, alone=True)
    try:
        restored = checkpointer.restore(template(learner, cfg.run.seeds))
    finally:
        checkpointer.close()
    if restored is None:
        raise UsageError(f"no readable checkpoint in {RunDir(run_dir).checkpoints}")
    state, _, step = restored
    if cfg.run.seeds > 1:
        state = jax.tree.map(lambda x: x[seed_index], state)
    return Run(cfg, env, learner, state, int(step))


def load_policy(run_dir, seed_index: int = 0):
    """The run's deterministic policy (newest checkpoint): `policy(obs [B, obs_dim]) -> action [B, act_dim]`, NumPy."""
    run = load(Path(run_dir), seed_index)
    act = run.act()
    size = run.env.observation_size

    def policy(obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, np.float32)
        if obs.ndim != 2 or obs.shape[1] != size:
            raise ValueError(f"observations must be [B, {size}], got {list(obs.shape)}")
        return np.asarray(act(jnp.asarray(obs)))

    return policy
