"""From `key=value` words to typed, frozen configs: `env=NAME algo=NAME [env.KEY=...] [algo.KEY=...] [KEY=...]`.

`env=` and `algo=` choose a registered env and algorithm (`mjxrl.registry`; default panda and sac);
`env.KEY` and `algo.KEY` set a field of the chosen one's config dataclass, where its defaults live;
the other keys are `RunConfig`'s and `run_dir`. A key given twice takes its last value (a table's row
overrides its scale's settings that way). Anything unknown or invalid is a `ConfigError` whose one
line names what was wrong and what is allowed. `expand` gives the runs of a multirun.
"""

import dataclasses
import itertools
import sys
import time
from pathlib import Path
from typing import Any

from agents.networks import NETWORKS
from mjxrl import cli
from mjxrl.cli import UsageError, build
from mjxrl.registry import ALGOS, ENVS, Registry, UnknownName

GROUPS: dict[str, Registry] = {"env": ENVS, "algo": ALGOS}
DEFAULTS = {"env": "panda", "algo": "sac"}
# hydra's names of the run directory, read as `run_dir` for one release with a note on stderr
RENAMED = {"hydra.run.dir": "run_dir", "hydra.sweep.dir": "run_dir"}

ConfigError = UsageError  # a configuration a user must change; the message is one line
PRESETS = ("quick", "thesis")


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """Options of the run itself (top-level keys)."""

    seed: int = 0  # the run's random seed (environments, networks, exploration)
    eval_seed: int = 1_000_003  # fixed, so evaluations of different runs see the same episodes
    eval_episodes: int = 256
    network: str = "default"  # default | thesis (2 x 100 tanh units, as the thesis trained)
    checkpoint_every: int = 5  # chunks between checkpoints (the last chunk is always saved)
    keep_checkpoints: int = 2
    seeds: int = 1  # independent seeds trained together in one program (vmap): seed, seed + 1, ...
    resume: bool = False  # continue from the newest readable checkpoint in run_dir
    devices: str = "1"  # data-parallel over a mesh of devices: "all" or a count (mjxrl/distributed.py)
    stop_success: float | None = None  # stop once the training success rate is >= this in stop_chunks chunks in a row
    stop_chunks: int = 2
    # the defaults the other keys start from: the env's and algorithm's `quick` words (mjxrl.registry)
    preset: str = "quick"  # quick (settings measured to solve a task sooner) | thesis (the papers')

    def __post_init__(self):
        if self.preset not in PRESETS:
            raise ValueError(f"preset must be one of {', '.join(PRESETS)}, got {self.preset!r}")
        if self.network not in NETWORKS:
            raise ValueError(f"network must be one of {', '.join(NETWORKS)}, got {self.network!r}")
        if self.devices != "all" and not (self.devices.isdigit() and int(self.devices) >= 1):
            raise ValueError(f"devices must be 'all' or a positive count, got {self.devices!r}")
        if self.stop_success is not None and not 0.0 < self.stop_success <= 1.0:
            raise ValueError(f"stop_success must be in (0, 1] or none, got {self.stop_success!r}")
        for name in ("eval_episodes", "checkpoint_every", "keep_checkpoints", "seeds", "stop_chunks"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")


@dataclasses.dataclass(frozen=True)
class Config:
    run: RunConfig
    env_name: str
    env: Any  # the env's config dataclass
    algo_name: str
    algo: Any  # the algorithm's config dataclass
    run_dir: Path

    def to_dict(self) -> dict:
        """The resolved configuration, as written into the run directory."""
        return {
            **dataclasses.asdict(self.run),
            "env": {"name": self.env_name, **dataclasses.asdict(self.env)},
            "algo": {"name": self.algo_name, **dataclasses.asdict(self.algo)},
            "run_dir": str(self.run_dir),
        }


def default_run_dir(root: str = "outputs") -> Path:
    return Path(root) / time.strftime("%Y-%m-%d/%H-%M-%S")


def _field_names(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def renamed(words: list[str]) -> list[str]:
    """`words` with hydra's names of the run directory read as `run_dir`, a one-line note on stderr each."""
    out = []
    for word in words:
        key, eq, value = word.partition("=")
        if eq and key in RENAMED:
            print(
                f"note: {key} is now {RENAMED[key]}; {key} is read as {RENAMED[key]} for one release", file=sys.stderr
            )
            word = f"{RENAMED[key]}={value}"
        out.append(word)
    return out


def _pairs(overrides: list[str]) -> list[tuple[str, str]]:
    pairs = []
    for item in overrides:
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise ConfigError(f"override '{item}' is not of the form key=value")
        pairs.append((key, value))
    return pairs


def _choices(pairs: list[tuple[str, str]]) -> dict[str, str]:
    choice = dict(DEFAULTS)
    for key, value in pairs:
        if key in GROUPS:
            try:
                GROUPS[key].get(value)
            except UnknownName as e:
                raise ConfigError(str(e)) from None
            choice[key] = value
    return choice


def _preset(pairs: list[tuple[str, str]], choice: dict[str, str]) -> list[tuple[str, str]]:
    """The words of the preset that `pairs` name (the last `preset=`; quick when none), for the chosen
    env and algorithm; they come before the user's, so any key given overrides them."""
    named = [value for key, value in pairs if key == "preset"]
    preset = named[-1] if named else RunConfig.preset
    if preset not in PRESETS:
        raise ConfigError(f"preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    if preset != "quick":
        return []
    return _pairs([*ENVS.get(choice["env"]).quick, *ALGOS.get(choice["algo"]).quick])


def choices(overrides: list[str]) -> dict[str, str]:
    """The env and algo that `overrides` select (panda and sac by default), each checked."""
    return _choices(_pairs(overrides))


def once(words: list[str]) -> None:
    """A key given twice among a user's words is a slip (the last would win without a word): refused.
    (A table's row may override its scale's keys: `reproduction` loads those words without this.)"""
    seen: dict[str, str] = {}
    for word in words:
        key = word.partition("=")[0]
        if "=" in word and key in seen:
            raise ConfigError(f"{key} is given twice ({seen[key]}, {word}); give it once")
        seen[key] = word


def load(overrides: list[str], run_dir: Path | None = None) -> Config:
    """A checked Config of `key=value` words; `run_dir` when the words name none (default
    outputs/DATE/TIME)."""
    pairs = _pairs(renamed(overrides))
    choice = _choices(pairs)
    pairs = _preset(pairs, choice) + pairs
    values: dict[str, dict] = {group: {} for group in GROUPS}
    top: dict[str, str] = {}
    top_keys = _field_names(RunConfig)
    for key, value in pairs:
        head, dot, rest = key.partition(".")
        if key in GROUPS:
            continue
        if key == "run_dir":
            if not value:
                raise ConfigError("run_dir must name a directory, got ''")
            run_dir = Path(value)
        elif dot and head in GROUPS:
            allowed = _field_names(GROUPS[head].get(choice[head]).config)
            if rest not in allowed:
                raise ConfigError(f"unknown config key '{key}'; {head} '{choice[head]}' has: {', '.join(allowed)}")
            values[head][rest] = value
        elif key in top_keys:
            top[key] = value
        else:
            groups = ", ".join(f"{g} ({'|'.join(r.names())})" for g, r in GROUPS.items())
            raise ConfigError(
                f"unknown config key '{key}'; top-level keys: {', '.join(top_keys)}, run_dir; groups: {groups}"
            )
    return Config(
        run=build(RunConfig, top),
        env_name=choice["env"],
        env=build(ENVS.get(choice["env"]).config, values["env"], "env."),
        algo_name=choice["algo"],
        algo=build(ALGOS.get(choice["algo"]).config, values["algo"], "algo."),
        run_dir=Path(run_dir) if run_dir is not None else default_run_dir(),
    )


def from_saved(saved: dict, run_dir: Path) -> Config:
    """The Config of a finished run from the `config.yaml` it wrote (see `Config.to_dict`)."""
    saved = dict(saved)
    env_values, algo_values = dict(saved.pop("env")), dict(saved.pop("algo"))
    saved.pop("run_dir", None)
    env_name, algo_name = env_values.pop("name"), algo_values.pop("name")
    try:
        env_cls, algo_cls = ENVS.get(env_name).config, ALGOS.get(algo_name).config
    except UnknownName as e:
        raise ConfigError(f"{run_dir}: {e}") from None
    return Config(
        run=build(RunConfig, saved),
        env_name=env_name,
        env=build(env_cls, env_values, "env."),
        algo_name=algo_name,
        algo=build(algo_cls, algo_values, "algo."),
        run_dir=run_dir,
    )


def expand(argv: list[str]) -> list[list[str]]:
    """The runs of a multirun: every combination of the comma-separated values of `argv`'s keys."""
    pairs = cli.split(argv)
    options = [[f"{k}={v}" for v in value.split(",")] for k, value in pairs]
    return [list(combo) for combo in itertools.product(*options)]


def help_text(doc: str, overrides: list[str]) -> str:
    """`--help [env=... algo=...]`: every top-level key, the groups, and every key of the selected env
    and algorithm with its default."""
    choice = choices([o for o in overrides if o.partition("=")[0] in GROUPS])
    lines = [cli.help_text(doc, RunConfig), f"  {'run_dir=outputs/DATE/TIME':<34} the run directory", ""]
    lines += ["Groups: " + "; ".join(f"{g}={'|'.join(r.names())}" for g, r in GROUPS.items()), ""]
    for group, registry in GROUPS.items():
        cls = registry.get(choice[group]).config
        lines += [
            f"{group}={choice[group]} keys (pass {group}=NAME --help for another):",
            *cli.keys_table(cls, f"{group}."),
        ]
        lines.append("")
    return "\n".join(lines).rstrip()
