"""One registry pattern for environments and algorithms: a name, its config dataclass, a factory,
and, for an env, the hooks generic code uses (its evaluation protocol, its planning problems).

    from mjxrl.registry import ENVS
    ENVS.register("my_task", MyConfig, MyTask, evaluation=MY_PROTOCOL)

is all a new env needs (see `envs.base` for the protocol its class follows); `python -m mjxrl.train
env=my_task` then trains it, `evaluate` evaluates it by its protocol and renders its videos. A new
evaluation protocol (`envs.base.Protocol`) is one file and its report, one line:

    REPORTS.register(MY_PROTOCOL, tables.Report(my_markdown, figures=("my_rate",), shown=("my_rate",)))
"""

from collections.abc import Callable
from typing import Any, NamedTuple

from agents import ppo, sac, td3
from envs import brax_env
from envs.base import Protocol
from envs.episodes import GENERIC
from envs.omni import evaluation as omni_evaluation
from envs.omni import primitive
from envs.panda import evaluation as panda_evaluation
from envs.panda import reach
from mjxrl import tables
from planners.sampling import env_problems


class UnknownName(KeyError):
    def __init__(self, kind: str, name: str, known: list[str]):
        super().__init__(name)
        self.message = f"unknown {kind} '{name}'; known: {', '.join(known)}"

    def __str__(self) -> str:
        return self.message


class Entry(NamedTuple):
    config: type  # frozen dataclass of the entry's options and defaults
    factory: Callable[..., Any]
    evaluation: Protocol = GENERIC  # envs: how `python -m mjxrl.evaluate` evaluates a trained policy
    # envs: (env, problem keys [N], start keys [N], planner config) -> planning problems, for envs
    # whose episodes planners can solve too (the Panda's: `planners.sampling.env_problems`)
    problems: Callable[..., Any] | None = None
    # the words `preset=quick` (the commands' default) puts before the user's for this env or
    # algorithm: settings measured to solve its task sooner than the dataclass defaults, which stay the
    # papers' (`preset=thesis`)
    quick: tuple[str, ...] = ()


class Registry:
    def __init__(self, kind: str):
        self.kind = kind
        self._entries: dict[str, Entry] = {}

    def register(self, name: str, config: type, factory: Callable[..., Any], **hooks: Any) -> None:
        if name in self._entries:
            raise ValueError(f"{self.kind} '{name}' is registered twice")
        self._entries[name] = Entry(config, factory, **hooks)

    def get(self, name: str) -> Entry:
        if name not in self._entries:
            raise UnknownName(self.kind, name, self.names())
        return self._entries[name]

    def names(self) -> list[str]:
        return sorted(self._entries)


class Reports:
    """The app's half of each evaluation protocol (`mjxrl.tables.Report`), by the protocol's name: the
    markdown of its results, the figures tables keep of a cell and show."""

    def __init__(self):
        self._reports: dict[str, tables.Report] = {}

    def register(self, protocol: Protocol, report: tables.Report) -> None:
        if protocol.name in self._reports:
            raise ValueError(f"protocol '{protocol.name}' has a report already")
        self._reports[protocol.name] = report

    def get(self, name: str) -> tables.Report:
        """The report of the protocol `name` (a result's "protocol"); the generic one for a protocol without."""
        return self._reports.get(name, tables.GENERIC)

    def names(self) -> list[str]:
        return list(self._reports)


ENVS = Registry("env")
ALGOS = Registry("algo")
REPORTS = Reports()


def _register_builtins() -> None:
    # progress shaping, and the run stops once its training success holds (the default Panda command
    # from 8 min to under 2 on two CPU cores: benchmarks/README.md, "The default command")
    quick = ("env.shaping=10", "stop_success=0.99")
    panda = {"evaluation": panda_evaluation.PROTOCOL, "problems": env_problems, "quick": quick}
    ENVS.register("panda", reach.ReachConfig, reach.PandaReach, **panda)
    for name in reach.SCENE_ENVS:
        ENVS.register(name, reach.scene_config(name), reach.PandaReach, **panda)
    REPORTS.register(panda_evaluation.PROTOCOL, tables.SAFETY)
    REPORTS.register(omni_evaluation.PROTOCOL, tables.PRIMITIVES)
    REPORTS.register(GENERIC, tables.GENERIC)
    omni = {"evaluation": omni_evaluation.PROTOCOL}
    ENVS.register("omni_primitive", primitive.PrimitiveConfig, primitive.OmniPrimitive, **omni)
    ENVS.register("brax", brax_env.BraxConfig, brax_env.BraxEnv)
    ALGOS.register("ppo", ppo.PPOConfig, ppo.make)
    ALGOS.register("sac", sac.SACConfig, sac.make, quick=("algo.num_envs=128",))  # 8x the envs, the same updates
    ALGOS.register("td3", td3.TD3Config, td3.make)
    ALGOS.register("ddpg", td3.DDPGConfig, td3.make)


_register_builtins()
