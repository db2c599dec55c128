"""Rollout videos with the MuJoCo renderer: GIFs of deterministic evaluation episodes.

Rendering needs an OpenGL backend: `MUJOCO_GL=egl` (the GPU machine's EGL, or Mesa's on a CPU
machine: Debian's `libegl1` and `libgl1-mesa-dri`) or `MUJOCO_GL=osmesa` (`libosmesa6`).
The Panda's frames show its collision capsules, the target (green sphere of the success radius)
and the episode's obstacles (red); the omni base's show the goal (green disc). Each frame carries
a caption with the outcome and the path length.
"""

from pathlib import Path

import jax
import mujoco
import numpy as np

RED, GREEN = [0.85, 0.2, 0.15, 0.8], [0.1, 0.75, 0.25, 0.6]


def rollout(env, act, steps: int):
    """Jitted: unbatched state -> (qpos, done, metrics) per step of `act(obs [1, D]) -> [1, A]` (compile once)."""

    def body(state, _):
        new = env.step(state, act(state.obs[None])[0])
        return new, (new.pipeline_state.qpos, new.done, new.metrics)

    return jax.jit(lambda s: jax.lax.scan(body, s, None, length=steps)[1])


def record(run, state, steps: int):
    """One episode of the compiled `rollout` from `state`: qpos per step (the start's first), metrics at its end."""
    qpos, done, metrics = run(state)
    done = np.asarray(done) > 0
    end = int(np.argmax(done)) + 1 if done.any() else steps
    qpos = np.concatenate([np.asarray(state.pipeline_state.qpos)[None], np.asarray(qpos)[:end]])
    return qpos, {k: float(np.asarray(v)[end - 1]) for k, v in jax.device_get(metrics).items()}


def _marker(world, kind: str, rgba, group: int = 3, **where) -> None:
    geom = {
        "box": mujoco.mjtGeom.mjGEOM_BOX,
        "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
        "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
        "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    }[kind]
    world.add_geom(type=geom, rgba=rgba, contype=0, conaffinity=0, group=group, **where)


def hide_payload(model: mujoco.MjModel, env) -> None:
    """Make the omni model's payload box invisible when the env carries none."""
    if getattr(env.config, "payload_mass", None) is not None and env.config.payload_mass <= 0:
        model.geom_rgba[model.geom("payload").id, 3] = 0.0


def write_gif(
    model, qpos, cam, captions, path: Path, size=(480, 360), fps: int = 10, option=None, fill=(255, 255, 255)
) -> Path:
    """Render each configuration of `qpos` (a prefix of the model's qpos) with its caption into a GIF."""
    from PIL import Image, ImageDraw

    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, size[1], size[0])
    frames = []
    for q, text in zip(qpos, captions, strict=True):
        q = np.asarray(q)
        data.qpos[: q.shape[0]] = q
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, cam, option)
        image = Image.fromarray(renderer.render())
        ImageDraw.Draw(image).text((8, 8), text, fill=fill)
        frames.append(image)
    renderer.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return path


def _scene(env, info):
    """The env's model with the episode's markers added; (model, caption-maker)."""
    spec = mujoco.MjSpec.from_file(str(_model_path(env)))
    world = spec.worldbody
    if "target" in info:  # the Panda
        _marker(world, "sphere", GREEN, size=[env.config.distance_threshold, 0, 0], pos=np.asarray(info["target"]))
        obstacles = info["obstacles"]
        kinds = (
            ("box", obstacles.boxes, lambda b: {"size": b[3:], "pos": b[:3]}),
            ("sphere", obstacles.spheres, lambda s: {"size": [s[3], 0, 0], "pos": s[:3]}),
            ("capsule", obstacles.capsules, lambda c: {"size": [c[6], 0, 0], "fromto": c[:6]}),
        )
        for kind, rows, where in kinds:
            for row in np.asarray(rows):
                if np.linalg.norm(row[:3]) < 5:  # padding rows sit far from the robot
                    _marker(world, kind, RED, **where(row))
    else:  # the omni base
        g = np.asarray(info["goal"])
        _marker(world, "cylinder", GREEN, group=0, size=[0.06, 0.002, 0], pos=[g[0], g[1], 0.002])
    return spec.compile()


def _model_path(env) -> Path:
    from envs.omni import MODEL_PATH as OMNI
    from envs.panda import MODEL_PATH as PANDA

    return OMNI if hasattr(env, "primitive_names") else PANDA


def caption(metrics: dict, env) -> str:
    ok = "success" if metrics.get("success", 0) > 0 else "no success"
    if "jd" in metrics:
        return f"{ok}   path JD {metrics['jd']:.2f} rad, CD {metrics['cd']:.2f} m, {int(metrics['steps'])} steps"
    angle = np.rad2deg(metrics["angle_err"])
    return f"{ok}   distance error {metrics['dist_err'] * 100:.1f} cm, angle error {angle:.1f} deg"


def render(env, info: dict, qpos: np.ndarray, text: str, path: Path, size=(480, 360), fps: int = 10) -> Path:
    model = _scene(env, info)
    hide_payload(model, env)
    option = mujoco.MjvOption()
    option.geomgroup[:] = 1
    cam = mujoco.MjvCamera()
    if "target" in info:
        cam.lookat[:], cam.distance, cam.azimuth, cam.elevation = [0.3, 0.0, 0.45], 2.0, 140, -22
    else:
        g = np.asarray(info["goal"])
        cam.lookat[:] = [g[0] / 2, g[1] / 2, 0.0]
        cam.distance, cam.azimuth, cam.elevation = 2.2 + 0.6 * float(np.linalg.norm(g[:2])), 90, -55
    captions = [f"step {k:3d}   {text}" for k in range(len(qpos))]
    return write_gif(model, qpos, cam, captions, path, size, fps, option)


def episodes(env, act, states, out_dir: Path, prefix: str = "episode") -> list[str]:
    """Record and render each of the (unbatched) `states`; the GIF paths."""
    paths, run = [], rollout(env, act, env.episode_length)
    for i, state in enumerate(states):
        qpos, metrics = record(run, state, env.episode_length)
        paths.append(str(render(env, state.info, qpos, caption(metrics, env), Path(out_dir) / f"{prefix}_{i}.gif")))
    return paths


def batched_to_list(states, n: int):
    return [jax.tree.map(lambda x, i=i: x[i], states) for i in range(n)]
