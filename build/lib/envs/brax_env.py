"""brax's own environments under our agents: `env=brax env.env_name=inverted_pendulum`.

A brax env ends an episode only by termination; `Task` (ours, as for every env) adds the time limit
(`episode_length`), `info["truncation"]`, the return and the NaN guard.
"""

import dataclasses

from brax import envs as brax_envs
from brax.envs.base import State

from envs.base import Task


@dataclasses.dataclass(frozen=True)
class BraxConfig:
    env_name: str = "inverted_pendulum"  # any name brax.envs.get_environment knows
    backend: str = "mjx"
    episode_length: int = 1000

    def __post_init__(self):
        known = sorted(brax_envs._envs)  # brax keeps its registry private
        if self.env_name not in known:
            raise ValueError(f"env.env_name must be one of {', '.join(known)}, got {self.env_name!r}")
        if self.episode_length <= 0:
            raise ValueError(f"env.episode_length must be > 0, got {self.episode_length!r}")


class BraxEnv(Task):
    """A brax env with our episode bookkeeping (time limit, return, truncation, NaN guard)."""

    def __init__(self, config: BraxConfig = BraxConfig()):
        self.config = config
        self.env = brax_envs.get_environment(config.env_name, backend=config.backend)

    @property
    def episode_length(self) -> int:
        return self.config.episode_length

    @property
    def observation_size(self) -> int:
        return self.env.observation_size

    @property
    def action_size(self) -> int:
        return self.env.action_size

    @property
    def backend(self) -> str:
        return self.env.backend

    @property
    def mj_model(self):
        return self.env.sys.mj_model

    def task_reset(self, rng) -> State:
        return self.env.reset(rng)

    def task_step(self, state: State, action) -> State:
        return self.env.step(state, action)
