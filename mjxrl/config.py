"""From the command line to typed, frozen configs.

Hydra composes `configs/` with the command line's overrides; the defaults of every environment and
algorithm live in their config dataclasses (registered as hydra schemas here, so the yaml files only
override). Anything unknown or invalid becomes a `ConfigError` whose message names what was wrong
and what is allowed.
"""

import dataclasses
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from agents.networks import NETWORKS
from mjxrl import cli
from mjxrl.cli import UsageError, build
from mjxrl.registry import ALGOS, ENVS, Registry, UnknownName

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"
GROUPS: dict[str, Registry] = {"env": ENVS, "algo": ALGOS}


ConfigError = UsageError  # a configuration a user must change; the message is one line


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
    resume: bool = False  # continue from the newest readable checkpoint in hydra.run.dir
    devices: str = "1"  # data-parallel over a mesh of devices: "all" or a count (mjxrl/distributed.py)

    def __post_init__(self):
        if self.network not in NETWORKS:
            raise ValueError(f"network must be one of {', '.join(NETWORKS)}, got {self.network!r}")
        if self.devices != "all" and not (self.devices.isdigit() and int(self.devices) >= 1):
            raise ValueError(f"devices must be 'all' or a positive count, got {self.devices!r}")
        for name in ("eval_episodes", "checkpoint_every", "keep_checkpoints", "seeds"):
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


def _register_schemas() -> None:
    """Every registered env and algorithm as a hydra group option: `_NAME_defaults` (which a yaml file
    of `configs/GROUP/` may extend) and, where no such file exists, `NAME` itself."""
    store = ConfigStore.instance()
    for group, registry in GROUPS.items():
        for name in registry.names():
            node = {"name": name, **dataclasses.asdict(registry.get(name).config())}
            store.store(group=group, name=f"_{name}_defaults", node=node)
            if not (CONFIG_DIR / group / f"{name}.yaml").is_file():
                store.store(group=group, name=name, node=node)


def _field_names(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _check_overrides(overrides: list[str]) -> None:
    """Reject unknown groups, group choices and keys before hydra sees them."""
    parsed = []
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override '{item}' is not of the form key=value")
        key, value = item.split("=", 1)
        key = key.lstrip("+~")
        parsed.append((key, value))
        if key in GROUPS:
            try:
                GROUPS[key].get(value)
            except UnknownName as e:
                raise ConfigError(str(e)) from None
    choice = _choices([f"{k}={v}" for k, v in parsed])
    top = _field_names(RunConfig)
    for key, _ in parsed:
        head, _, rest = key.partition(".")
        if key in GROUPS or head == "hydra":
            continue
        if head in GROUPS:
            allowed = _field_names(GROUPS[head].get(choice[head]).config)
            if rest not in allowed:
                raise ConfigError(f"unknown config key '{key}'; {head} '{choice[head]}' has: {', '.join(allowed)}")
        elif key not in top:
            groups = ", ".join(f"{g} ({'|'.join(r.names())})" for g, r in GROUPS.items())
            raise ConfigError(f"unknown config key '{key}'; top-level keys: {', '.join(top)}; groups: {groups}")


def load(overrides: list[str]) -> Config:
    """Compose `configs/` with command-line `overrides` into a checked Config."""
    if not CONFIG_DIR.is_dir():
        raise ConfigError(f"config directory {CONFIG_DIR} is missing; install with `pip install -e .`")
    _check_overrides(overrides)
    _register_schemas()
    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
            cfg = compose("config", overrides=overrides, return_hydra_config=True)
        run_dir = Path(cfg.hydra.run.dir)
        values = {k: OmegaConf.select(cfg, k) for k in cfg if k != "hydra"}
        values = {
            k: OmegaConf.to_container(v, resolve=True) if isinstance(v, DictConfig) else v for k, v in values.items()
        }
    except (HydraException, OmegaConfBaseException) as e:
        raise ConfigError(str(e).strip().splitlines()[0]) from None
    env_values, algo_values = values.pop("env"), values.pop("algo")
    env_name, algo_name = env_values.pop("name"), algo_values.pop("name")
    return Config(
        run=build(RunConfig, values),
        env_name=env_name,
        env=build(ENVS.get(env_name).config, env_values, "env."),
        algo_name=algo_name,
        algo=build(ALGOS.get(algo_name).config, algo_values, "algo."),
        run_dir=run_dir,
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


def _choices(overrides: list[str]) -> dict[str, str]:
    """The env and algo that `overrides` select (the defaults of configs/config.yaml otherwise)."""
    choice = {}
    for entry in OmegaConf.load(CONFIG_DIR / "config.yaml").get("defaults", []):
        if isinstance(entry, DictConfig | dict):
            choice.update({g: n for g, n in dict(entry).items() if g in GROUPS})
    for item in overrides:
        key, _, value = item.partition("=")
        if key in GROUPS and value in GROUPS[key].names():
            choice[key] = value
    return choice


def help_text(doc: str, overrides: list[str]) -> str:
    """`python -m mjxrl.train --help [env=... algo=...]`: every top-level key, the groups, and every
    key of the selected env and algorithm with its default."""
    choice = _choices(overrides)
    lines = [cli.help_text(doc, RunConfig), "  hydra.run.dir=outputs/DATE/TIME   the run directory", ""]
    lines += ["Groups: " + "; ".join(f"{g}={'|'.join(r.names())}" for g, r in GROUPS.items()), ""]
    for group, registry in GROUPS.items():
        cls = registry.get(choice[group]).config
        lines += [
            f"{group}={choice[group]} keys (pass {group}=NAME --help for another):",
            *cli.keys_table(cls, f"{group}."),
        ]
        lines.append("")
    return "\n".join(lines).rstrip()
