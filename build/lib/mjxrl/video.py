"""Rollout videos with the MuJoCo renderer: GIFs of deterministic evaluation episodes.

Rendering needs an OpenGL backend: `MUJOCO_GL=egl` (the GPU machine's EGL, or Mesa's on a CPU
machine: Debian's `libegl1` and `libgl1-mesa-dri`) or `MUJOCO_GL=osmesa` (`libosmesa6`). What a
frame shows comes from the env (`envs.base.Task`): its `render_model()`, the `markers(info)` of the
episode (the Panda's target and obstacles, the omni base's goal), its `camera(info)` and, under the
frame, its `caption(final metrics)`.
"""

import warnings
from pathlib import Path

import jax
import mujoco
import numpy as np

from envs import episodes
from envs.base import Camera, Marker
from mjxrl import curves
from planners import maps

GEOMS = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
}


def _draw(scene: mujoco.MjvScene, marker: Marker) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    rgba = np.asarray(marker.rgba, np.float32)
    if marker.fromto is not None:
        mujoco.mjv_initGeom(geom, GEOMS[marker.kind], np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
        a, b = np.asarray(marker.fromto[:3], np.float64), np.asarray(marker.fromto[3:], np.float64)
        mujoco.mjv_connector(geom, GEOMS[marker.kind], float(marker.size[0]), a, b)
    else:
        size = np.zeros(3)
        size[: len(marker.size)] = marker.size
        mujoco.mjv_initGeom(geom, GEOMS[marker.kind], size, np.asarray(marker.pos, np.float64), np.eye(3).ravel(), rgba)
    scene.ngeom += 1


def check_renderer() -> None:
    """Make and free a tiny renderer: raises what `mujoco.Renderer` raises where none can be made."""
    with warnings.catch_warnings():  # GLFW's warnings on a machine with no display: the error says it
        warnings.simplefilter("ignore")
        renderer = mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>"), 8, 8)
    renderer.close()


def write_gif(
    model: mujoco.MjModel,
    qpos,
    camera: Camera,
    captions: list[str],
    path: Path,
    markers: list[Marker] = (),
    size=(480, 360),
    fps: int = 10,
    fill=(255, 255, 255),
) -> Path:
    """Render each configuration of `qpos` (a prefix of the model's qpos) with the `markers` and its caption."""
    from PIL import Image, ImageDraw

    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, size[1], size[0])
    cam = mujoco.MjvCamera()
    cam.lookat[:], cam.distance, cam.azimuth, cam.elevation = (
        camera.lookat,
        camera.distance,
        camera.azimuth,
        camera.elevation,
    )
    option = mujoco.MjvOption()
    option.geomgroup[:] = 1
    frames = []
    for q, text in zip(qpos, captions, strict=True):
        q = np.asarray(q)
        data.qpos[: q.shape[0]] = q
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, cam, option)
        for marker in markers:
            _draw(renderer.scene, marker)
        image = Image.fromarray(renderer.render())
        ImageDraw.Draw(image).text((8, 8), text, fill=fill)
        frames.append(image)
    renderer.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return path


def record(env, act, states):
    """Run the batched `states` to their ends: (qpos per step [B][T_i + 1], final metrics [B] as floats)."""
    length = env.episode_bound

    def run(states):
        def trace(s):
            return s.pipeline_state.qpos, s.done

        return episodes.run(env, lambda obs, _: act(obs), states, jax.random.PRNGKey(0), length, trace)

    final, (qpos, done) = jax.device_get(jax.jit(run)(states))
    start = np.asarray(jax.device_get(states.pipeline_state.qpos))
    paths, metrics = [], []
    for i in range(start.shape[0]):
        d = np.asarray(done[i]) > 0
        end = int(np.argmax(d)) + 1 if d.any() else length
        paths.append(np.concatenate([start[i][None], np.asarray(qpos[i])[:end]]))
        metrics.append({k: float(np.asarray(v)[i]) for k, v in final.items()})
    return paths, metrics


def episodes_gifs(env, act, states, out_dir: Path, prefix: str = "episode") -> list[str]:
    """GIFs of the deterministic policy `act(obs [B, D]) -> [B, A]` from each of the batched `states`."""
    model = env.render_model()
    paths, finals = record(env, act, states)
    out = []
    for i, (qpos, final) in enumerate(zip(paths, finals, strict=True)):
        info = jax.tree.map(lambda x, i=i: x[i], states.info)
        text = env.caption(final)
        captions = [f"step {k:3d}   {text}" for k in range(len(qpos))]
        gif = write_gif(model, qpos, env.camera(info), captions, Path(out_dir) / f"{prefix}_{i}.gif", env.markers(info))
        out.append(str(gif))
    return out


def navigation(m: maps.Map, env, run: dict, path: Path, fps: int = 10) -> None:
    """A GIF of one navigation run (`mjxrl.navigation`) rendered with MuJoCo: the base, the map's walls
    (grey), the obstacles the map does not show (red, drawn from the start though the robot only learns
    of them on the way), the goal (green)."""
    h, w = m.occupied.shape
    hidden = {tuple(c) for c in run["hidden"]}
    blocks = m.occupied.copy()
    for r, c in hidden:
        blocks[r, c] = True
    markers = []
    for r, c in np.argwhere(blocks):
        x, y = maps.cell_center(m, (r, c))
        rgba = (0.85, 0.15, 0.1, 1) if (r, c) in hidden else (0.45, 0.45, 0.5, 1)
        markers.append(Marker("box", (m.cell / 2, m.cell / 2, 0.15), rgba, (x, y, 0.15)))
    gx, gy = maps.cell_center(m, tuple(run["goal"]))
    markers.append(Marker("cylinder", (0.1, 0.002, 0.0), (0.1, 0.7, 0.2, 1), (gx, gy, 0.002)))
    center = (m.origin[0] + w * m.cell / 2, m.origin[1] + h * m.cell / 2, 0.0)
    camera = Camera(lookat=center, distance=1.2 * max(w, h) * m.cell, azimuth=90.0, elevation=-60.0)
    poses = curves.driven_poses(run)
    summary = f"{run['outcome']} ({len(run['primitives'])} primitives, {run['replans']} replans)"
    captions = [f"t = {k * env.dt:5.1f} s   {summary}" for k in range(len(poses))]
    write_gif(env.render_model(), poses, camera, captions, path, markers, fps=fps, fill=(0, 0, 0))
