"""brax's own environments under our agents: `env=brax env.env_name=inverted_pendulum`.

A brax env ends an episode only by termination; `EpisodeWrapper` (brax's own) adds the time limit and
`info["truncation"]`, which our rollouts use to bootstrap truncated episodes. We add the episode's
return to `metrics`, as our envs report it.
"""

import dataclasses

import jax.numpy as jnp
from brax import envs as brax_envs
from brax.envs.base import State, Wrapper
from brax.envs.wrappers.training import EpisodeWrapper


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


class _EpisodeReturn(Wrapper):
    """The return so far in `metrics["return"]`; inside `EpisodeWrapper`, which then sees the key."""

    def reset(self, rng) -> State:
        state = self.env.reset(rng)
        return state.replace(metrics={**state.metrics, "return": jnp.zeros(())})

    def step(self, state: State, action) -> State:
        nstate = self.env.step(state, action)
        return nstate.replace(metrics={**nstate.metrics, "return": state.metrics["return"] + nstate.reward})


class BraxEnv(Wrapper):
    """A brax env with a time limit and the episode return in `metrics["return"]`."""

    def __init__(self, config: BraxConfig = BraxConfig()):
        self.config = config
        env = brax_envs.get_environment(config.env_name, backend=config.backend)
        super().__init__(EpisodeWrapper(_EpisodeReturn(env), config.episode_length, action_repeat=1))

    @property
    def episode_length(self) -> int:
        return self.config.episode_length
