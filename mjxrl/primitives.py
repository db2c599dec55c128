"""The omni base's library of learned movement primitives.

Trained policies are saved as bundles (`mjxrl.policies`) under `mjxrl/bundles/<variant>/` (`no_payload`,
`payload`, `conditioned`: 0-5 kg anywhere on the deck, observed); `load(variant)` returns a `Library`
whose `act(obs)` drives any of the eight primitives, picked by name through `index(name)` and an
episode of the env's `problem`. The table of their errors is `envs.omni.evaluation.table`.
`kinematic()` is the baseline beside them: a proportional controller written from the drive
kinematics, no learning.
"""

from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from mjxrl import policies
from mjxrl.errors import UsageError
from robots import omni
from robots.omni import PRIMITIVE_INDEX, PRIMITIVES

LIBRARY = Path(__file__).resolve().parent / "bundles"  # the shipped primitive policies
VARIANTS = ("no_payload", "payload", "conditioned")


class Library(NamedTuple):
    env: Any  # the OmniPrimitive env the policy was trained on
    act: Any  # jitted obs [B, 18] -> wheel commands [B, 3]
    variant: str
    env_steps: int

    @staticmethod
    def index(name: str) -> int:
        if name not in PRIMITIVES:
            raise UsageError(f"unknown primitive '{name}'; known: {', '.join(PRIMITIVES)}")
        return PRIMITIVE_INDEX[name]


def kinematic(gain: float = 0.7, max_speed: float = 0.2) -> Library:
    """The drive-kinematics controller: body velocity = `gain` x the error to the goal (observed in the
    body frame; translation clipped to `max_speed` m/s), mapped to wheel commands by the inverse
    kinematics. A payload is not modelled: it is the analytic controller the paper's learning replaces."""
    from envs.omni.primitive import OmniPrimitive, PrimitiveConfig

    @jax.jit
    def act(obs):
        v = jnp.concatenate([jnp.clip(obs[:, :2] * gain, -max_speed, max_speed), obs[:, 2:3] * gain], 1)
        return jnp.clip(omni.wheel_speeds(v) / omni.MAX_WHEEL_SPEED, -1.0, 1.0)

    return Library(OmniPrimitive(PrimitiveConfig()), act, "kinematic", 0)


def load(variant: str = "no_payload", root: Path = LIBRARY) -> Library:
    if variant == "kinematic":
        return kinematic()
    path = Path(root) / variant
    if not path.is_dir():
        known = sorted(p.name for p in Path(root).iterdir() if p.is_dir()) if Path(root).is_dir() else []
        there = ", ".join(known) or "none"
        raise UsageError(f"no primitive policies '{variant}' in {root}; there are: {there}")
    policy = policies.load(path)
    if policy.cfg.env_name != "omni_primitive":
        raise UsageError(f"{path} holds a policy for '{policy.cfg.env_name}', not omni_primitive")
    return Library(policy.env, policy.act, variant, policy.env_steps)
