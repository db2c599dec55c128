"""A primitive policy's rollout step by step: the pose after each 1 s action, its distance off the
straight segment from start to goal, and the policy's action: for PPO its mean before the env's clip
to [-1, 1] (where a mean far past the bound leaves the surrogate no gradient), for the off-policy
agents their squashed deterministic action.

    python benchmarks/primitive_trace.py [--policy mjxrl/bundles/no_payload] [--primitives a,b]
        [--out DIR] [--name primitive_trace]

Each primitive from its nominal start (no start offset), the deterministic policy. Writes
`<name>.json`: per primitive, per step the action (3 wheels), the pose (x, y, yaw) after it and its
distance off the segment, the final distance and angle errors and the largest excursion; prints one
line a step.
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
from envs.omni.evaluation import excursion  # noqa: E402
from mjxrl import policies  # noqa: E402
from robots.omni import PRIMITIVE_INDEX, PRIMITIVES  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def trace(policy: Path, names: list[str], quiet: bool = False) -> dict:
    """{"policy", "env_steps", "primitives": {name: steps (action, pose, off the segment), final errors,
    success, the largest |action| and excursion}} of the primitive policy bundle `policy`, each primitive
    from its nominal start."""
    cfg, env, learner, state, env_steps = policies.load_state(policy)
    if cfg.algo_name == "ppo":
        mean = jax.jit(lambda obs: ppo.unclipped_policy(learner, state, obs))
    else:
        mean = jax.jit(lambda obs: learner.policy(state, obs))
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
            off = float(excursion(pose[None, None], np.zeros((1, 3)), np.asarray(problem["goal"])[None])[0])
            steps.append({"mean": raw.round(4).tolist(), "pose": pose.round(4).tolist(), "off_cm": round(off * 100, 2)})
            if not quiet:
                print(
                    f"{name:14s} t{t}  mean {np.array2string(raw, precision=2):22s} pose {np.round(pose, 3)} "
                    f"off {off * 100:.1f} cm"
                )
        m = s.metrics
        record["primitives"][name] = {
            "steps": steps,
            "dist_err_cm": round(float(m["dist_err"]) * 100, 3),
            "angle_err_deg": round(float(np.rad2deg(m["angle_err"])), 3),
            "success": bool(m["success"] > 0),
            "max_abs_mean": round(float(np.max(np.abs([st["mean"] for st in steps]))), 3),
            "excursion_cm": max(st["off_cm"] for st in steps),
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
    if cfg.env_name != "omni_primitive":
        p.error(f"--policy: {args.policy} is a policy for {cfg.env_name}, not omni_primitive")
    record = {**header("primitive_trace"), **trace(args.policy, names)}
    print(write(args.name, record, args.out, args.overwrite))


if __name__ == "__main__":
    main()
