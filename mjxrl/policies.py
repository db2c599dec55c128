"""A trained policy as a small bundle: its config and only the state it acts on.

`save(run_dir, out_dir)` reads a run's newest checkpoint and writes `out_dir/config.yaml` (the run's
resolved config), `out_dir/policy.npz` (the leaves of the training state that the deterministic
policy reads: its network parameters and observation statistics, found by tracing the policy, so
no agent needs its own export code) and `out_dir/meta.json`. `load(out_dir)` rebuilds the env and
the agent from the config and returns the jitted policy `obs [B, obs_dim] -> action [B, act_dim]`.
Bundles are data: `.npz` read with `allow_pickle=False`, the config through safe YAML.
"""

import json
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from mjxrl import config, runs
from mjxrl.errors import UsageError


class Policy(NamedTuple):
    cfg: config.Config
    env: Any
    act: Any  # jitted obs [B, obs_dim] -> action [B, act_dim], deterministic
    env_steps: int


def _used_leaves(policy, state, obs) -> list[int]:
    """Indices of the leaves of `state` that `policy(state, obs)` reads."""
    leaves, treedef = jax.tree.flatten(state)

    def f(leaves, obs):
        return policy(jax.tree.unflatten(treedef, leaves), obs)

    jaxpr = jax.make_jaxpr(f)(leaves, obs).jaxpr
    used = {id(v) for eqn in jaxpr.eqns for v in eqn.invars if not hasattr(v, "val")}
    used |= {id(v) for v in jaxpr.outvars if not hasattr(v, "val")}
    return [i for i, v in enumerate(jaxpr.invars[: len(leaves)]) if id(v) in used]


def save(run_dir: Path, out_dir: Path, seed_index: int = 0) -> Path:
    """Write the policy bundle of the run in `run_dir` (one seed of it) to `out_dir`."""
    run = runs.load(Path(run_dir), seed_index)
    cfg, env, learner, state, step = run
    obs = jnp.zeros((1, env.observation_size), jnp.float32)
    used = _used_leaves(learner.policy, state, obs)
    leaves = jax.device_get(jax.tree.leaves(state))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    np.savez(out_dir / "policy.npz", **{f"leaf_{i:05d}": np.asarray(leaves[i]) for i in used})
    saved = yaml.safe_load(runs.RunDir(run_dir).config.read_text())
    saved["seeds"] = 1
    saved["seed"] = saved.get("seed", 0) + seed_index
    (out_dir / "config.yaml").write_text(yaml.safe_dump(saved, sort_keys=False))
    meta = {
        "env": cfg.env_name,
        "algo": cfg.algo_name,
        "env_steps": int(step),
        "leaves": len(used),
        "observation_size": env.observation_size,
        "action_size": env.action_size,
        "source": str(run_dir),
    }
    (out_dir / "meta.json").write_text(json.dumps(meta, indent=2) + "\n")
    return out_dir


def load(bundle: Path) -> Policy:
    """The policy of a bundle written by `save`; ConfigError (one line) when it is not one."""
    cfg, env, learner, state, env_steps = load_state(bundle)
    act = jax.jit(lambda obs: learner.policy(state, obs))
    return Policy(cfg, env, act, env_steps)


def load_state(bundle: Path) -> runs.Run:
    """(cfg, env, learner, state, env_steps) of a bundle: its training state with the leaves the policy
    reads filled in (every other leaf zero)."""
    bundle = Path(bundle)
    for name in ("config.yaml", "policy.npz", "meta.json"):
        if not (bundle / name).is_file():
            raise UsageError(f"{bundle} is not a policy bundle: {name} is missing")
    cfg = config.from_saved(yaml.safe_load((bundle / "config.yaml").read_text()), bundle)
    env, learner = runs.build(cfg, check=False)
    template = runs.template(learner)
    leaves, treedef = jax.tree.flatten(template)
    with np.load(bundle / "policy.npz", allow_pickle=False) as saved:
        values = dict(saved)
    filled = []
    for i, leaf in enumerate(leaves):
        value = values.get(f"leaf_{i:05d}")
        if value is not None and value.shape != leaf.shape:
            raise UsageError(f"{bundle}: leaf {i} has shape {value.shape}, the agent needs {leaf.shape}")
        filled.append(jnp.asarray(value) if value is not None else jnp.zeros(leaf.shape, leaf.dtype))
    state = jax.tree.unflatten(treedef, filled)
    meta = json.loads((bundle / "meta.json").read_text())
    return runs.Run(cfg, env, learner, state, int(meta["env_steps"]))
