"""The omni base's learned movement primitives: their evaluation and their library.

`evaluate(env, act, runs, seed)` runs every primitive of an `omni_primitive` env `runs` times from
seeded start offsets with the deterministic policy and reports, per primitive, the mean final
distance error (cm), mean final angle error (deg) and successes / runs, the paper's Table 1 beside.

The library: trained policies saved as bundles (`mjxrl.policies`) under `envs/omni/policies/<variant>/`
(`no_payload`, `payload`); `load(variant)` returns a `Library` whose `act(obs)` drives any of the
eight primitives, picked by name through `index(name)` and the env's `reset_to`.
"""

from pathlib import Path
from typing import Any, NamedTuple

import jax
import numpy as np

from envs.omni.primitive import PAPER_TABLE1, PRIMITIVE_INDEX, PRIMITIVES
from mjxrl import config, policies

LIBRARY = Path(__file__).resolve().parents[1] / "envs" / "omni" / "policies"
VARIANTS = ("no_payload", "payload")


class Library(NamedTuple):
    env: Any  # the OmniPrimitive env the policy was trained on
    act: Any  # jitted obs [B, 18] -> wheel commands [B, 3]
    variant: str
    env_steps: int

    @staticmethod
    def index(name: str) -> int:
        if name not in PRIMITIVES:
            raise config.ConfigError(f"unknown primitive '{name}'; known: {', '.join(PRIMITIVES)}")
        return PRIMITIVE_INDEX[name]


def load(variant: str = "no_payload", root: Path = LIBRARY) -> Library:
    path = Path(root) / variant
    if not path.is_dir():
        known = sorted(p.name for p in Path(root).iterdir() if p.is_dir()) if Path(root).is_dir() else []
        there = ", ".join(known) or "none"
        raise config.ConfigError(f"no primitive policies '{variant}' in {root}; there are: {there}")
    policy = policies.load(path)
    if policy.cfg.env_name != "omni_primitive":
        raise config.ConfigError(f"{path} holds a policy for '{policy.cfg.env_name}', not omni_primitive")
    return Library(policy.env, policy.act, variant, policy.env_steps)


def evaluate(env, act, runs: int, seed: int) -> dict:
    """Per primitive of `env`: errors and successes over `runs` episodes (deterministic policy)."""
    names = env.primitive_names
    index = np.repeat([PRIMITIVE_INDEX[n] for n in names], runs)
    keys = jax.random.split(jax.random.PRNGKey(seed), index.shape[0])

    def run(index, keys):
        state = jax.vmap(env.reset_to)(index, keys)

        def body(state, _):
            return jax.vmap(env.step)(state, act(state.obs)), None

        state, _ = jax.lax.scan(body, state, None, length=env.episode_length)
        return state.metrics

    m = jax.device_get(jax.jit(run)(index, keys))
    out = {}
    for i, name in enumerate(names):
        sl = slice(i * runs, (i + 1) * runs)
        success = m["success"][sl] > 0
        out[name] = {
            "dist_err_cm": float(np.mean(m["dist_err"][sl]) * 100),
            "angle_err_deg": float(np.rad2deg(np.mean(m["angle_err"][sl]))),
            "success_rate": float(np.mean(success)),
            "successes": int(success.sum()),
            "runs": runs,
            "dist_err_cm_p95": float(np.percentile(m["dist_err"][sl], 95) * 100),
            "angle_err_deg_p95": float(np.rad2deg(np.percentile(m["angle_err"][sl], 95))),
        }
    return out


def markdown(primitives: dict, title: str) -> list[str]:
    lines = [
        f"## {title}",
        "",
        "| primitive | dist. error cm | angle error deg | successes / runs | paper dist. cm | paper angle deg "
        "| paper successes / runs |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, r in primitives.items():
        p = PAPER_TABLE1[name]
        lines.append(
            f"| {name} | {r['dist_err_cm']:.2f} | {r['angle_err_deg']:.2f} | {r['successes']} / {r['runs']} "
            f"| {p[0]:g} | {p[1]:g} | {p[2]} / {p[3]} |"
        )
    return lines
