"""One registry pattern for environments and algorithms: a name, its config dataclass, a factory."""

from collections.abc import Callable
from typing import Any, NamedTuple


class UnknownName(KeyError):
    def __init__(self, kind: str, name: str, known: list[str]):
        super().__init__(name)
        self.message = f"unknown {kind} '{name}'; known: {', '.join(known)}"

    def __str__(self) -> str:
        return self.message


class Entry(NamedTuple):
    config: type  # frozen dataclass of the entry's options and defaults
    factory: Callable[..., Any]


class Registry:
    def __init__(self, kind: str):
        self.kind = kind
        self._entries: dict[str, Entry] = {}

    def register(self, name: str, config: type, factory: Callable[..., Any]) -> None:
        if name in self._entries:
            raise ValueError(f"{self.kind} '{name}' is registered twice")
        self._entries[name] = Entry(config, factory)

    def get(self, name: str) -> Entry:
        if name not in self._entries:
            raise UnknownName(self.kind, name, self.names())
        return self._entries[name]

    def names(self) -> list[str]:
        return sorted(self._entries)


ENVS = Registry("env")
ALGOS = Registry("algo")


def _register_builtins() -> None:
    from agents import ppo, sac, td3
    from envs import brax_env
    from envs.omni import primitive
    from envs.panda import reach

    ENVS.register("panda", reach.ReachConfig, reach.PandaReach)
    for name in reach.SCENE_ENVS:
        ENVS.register(name, reach.scene_config(name), reach.PandaReach)
    ENVS.register("omni_primitive", primitive.PrimitiveConfig, primitive.OmniPrimitive)
    ENVS.register("brax", brax_env.BraxConfig, brax_env.BraxEnv)
    ALGOS.register("ppo", ppo.PPOConfig, ppo.make)
    ALGOS.register("sac", sac.SACConfig, sac.make)
    ALGOS.register("td3", td3.TD3Config, td3.make)
    ALGOS.register("ddpg", td3.DDPGConfig, td3.make)


_register_builtins()
