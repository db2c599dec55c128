"""A primitive policy's rollout step by step: the pose after each 1 s action and the policy's mean
before the env's clip to [-1, 1] (where a mean far past the bound leaves the surrogate no gradient).

    python benchmarks/primitive_trace.py [--policy mjxrl/bundles/no_payload] [--primitives a,b]
        [--out DIR] [--name primitive_trace]

Each primitive from its nominal start (no start offset), the deterministic policy. Writes
`<name>.json`: per primitive, per step the unclipped mean (3 wheels), the pose (x, y, yaw) after it,
and the final distance and angle errors; prints one line a step.
"""

from pathlib import Path

from mjxrl import runtime  # noqa: E402

runtime.configure()

# isort: split
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from common import arguments, header, write  # noqa: E402

from agents import ppo  # noqa: E402
from mjxrl import policies  # noqa: E402
from robots.omni import PRIMITIVE_INDEX, PRIMITIVES  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def trace(policy: Path, names: list[str], quiet: bool = False) -> dict:
    """{"policy", "env_steps", "primitives": {name: steps (unclipped mean, pose), final errors, success,
    the largest |mean|}} of the PPO primitive policy bundle `policy`, each primitive from its nominal start."""
    cfg, env, learner, state, env_steps = policies.load_state(policy)
    mean = jax.jit(lambda obs: ppo.unclipped_policy(learner, state, obs))
    step = jax.jit(env.step)
    record = {"policy": str(policy), "env_steps": env_steps, "primitives": {}}
    for name in names:
        problem = env.problem(jnp.int32(PRIMITIVE_INDEX[name]), jax.random.PRNGKey(0))
        s = env.reset_to({**problem, "start": jnp.zeros(3)}, jax.random.PRNGKey(1))
        steps = []
        for t in range(env.config.max_steps):
            raw = np.asarray(mean(s.obs[None]))[0]
            s = step(s, jnp.clip(jnp.asarray(raw), -1.0, 1.0))
            pose = np.asarray(s.pipeline_state.qpos[:3])
            steps.append({"mean": raw.round(4).tolist(), "pose": pose.round(4).tolist()})
            if not quiet:
                print(f"{name:14s} t{t}  mean {np.array2string(raw, precision=2):22s} pose {np.round(pose, 3)}")
        m = s.metrics
        record["primitives"][name] = {
            "steps": steps,
            "dist_err_cm": round(float(m["dist_err"]) * 100, 3),
            "angle_err_deg": round(float(np.rad2deg(m["angle_err"])), 3),
            "success": bool(m["success"] > 0),
            "max_abs_mean": round(float(np.max(np.abs([st["mean"] for st in steps]))), 3),
        }
    return record


def main() -> None:
    p = arguments(__doc__, "primitive_trace")
    p.add_argument("--policy", type=Path, default=ROOT / "mjxrl" / "bundles" / "no_payload")
    p.add_argument("--primitives", default=",".join(PRIMITIVES))
    args = p.parse_args()
    names = [n for n in args.primitives.split(",") if n]
    unknown = [n for n in names if n not in PRIMITIVES]
    if unknown or not names:
        p.error(f"--primitives: unknown {unknown or 'none'}; known: {', '.join(PRIMITIVES)}")
    cfg = policies.load_state(args.policy).cfg
    if cfg.algo_name != "ppo" or cfg.env_name != "omni_primitive":
        p.error(f"--policy: {args.policy} is {cfg.env_name}/{cfg.algo_name}, not an omni_primitive PPO policy")
    record = {**header("primitive_trace"), **trace(args.policy, names)}
    print(write(args.name, record, args.out, args.overwrite))


if __name__ == "__main__":
    main()
