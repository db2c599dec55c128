"""The shared collision model against MuJoCo's own geometry and distances, and NumPy brute force."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from robots import collision as C
from robots import panda
from robots.panda import MODEL_PATH

RNG = np.random.default_rng(7)


def random_q(n: int, rng=RNG) -> np.ndarray:
    return rng.uniform(panda.Q_MIN, panda.Q_MAX, (n, 7)).astype(np.float32)


@pytest.fixture(scope="module")
def mj():
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    return model, mujoco.MjData(model)


def test_capsules_follow_mujoco_kinematics(mj):
    """Capsule end points from our kinematics equal MuJoCo's geom frames of the same MJCF."""
    model, data = mj
    names = [c[4] for c in C.robot_capsules()]
    qs = random_q(20, np.random.default_rng(7))  # its own draws: the module's RNG moves with test order
    ends = jax.jit(jax.vmap(C.capsule_ends))(qs)
    for q, ours in zip(qs, np.asarray(ends), strict=True):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        for c, name in enumerate(names):
            g = model.geom(name).id
            half = model.geom_size[g, 1] * data.geom_xmat[g].reshape(3, 3)[:, 2]
            ref = np.stack([data.geom_xpos[g] - half, data.geom_xpos[g] + half])
            np.testing.assert_allclose(ours[c], ref, atol=2e-5)


def test_spheres_cover_their_capsules():
    """Every point of every capsule lies inside one of the spheres covering it (NumPy, random points)."""
    model = C.robot_spheres()
    for c, (_, a, b, r, _) in enumerate(C.robot_capsules()):
        t = RNG.uniform(0, 1, (4000, 1))
        direction = RNG.normal(size=(4000, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        points = a + t * (b - a) + direction * r * RNG.uniform(0, 1, (4000, 1)) ** (1 / 3)
        mine = model.capsule == c
        d = np.linalg.norm(points[:, None] - model.local[mine][None], axis=-1) - model.radius[mine][None]
        assert np.all(d.min(axis=1) <= 1e-9)
        assert np.all(model.radius[mine] <= 1.07 * r + 1e-9)  # and the cover is tight


def _box_sdf_bruteforce(p: np.ndarray, centre, half, n: int = 101) -> np.ndarray:
    """Distance to a box's surface by a dense grid of surface points, signed by an inside test."""
    u = np.linspace(-1, 1, n)
    faces = []
    for axis in range(3):
        for side in (-1, 1):
            a, b = np.meshgrid(u, u)
            face = np.zeros((a.size, 3))
            others = [k for k in range(3) if k != axis]
            face[:, axis] = side
            face[:, others[0]], face[:, others[1]] = a.ravel(), b.ravel()
            faces.append(face)
    surface = centre + np.concatenate(faces) * half
    d = np.linalg.norm(p[:, None] - surface[None], axis=-1).min(axis=1)
    inside = np.all(np.abs(p - centre) < half, axis=1)
    return np.where(inside, -d, d)


def test_box_sdf_against_bruteforce():
    centre, half = np.array([0.3, -0.1, 0.4]), np.array([0.1, 0.05, 0.2])
    p = centre + RNG.uniform(-0.4, 0.4, (300, 3))
    ours = np.asarray(C.box_sdf(jnp.asarray(p, jnp.float32), jnp.asarray(np.r_[centre, half], jnp.float32)))
    ref = _box_sdf_bruteforce(p, centre, half)
    np.testing.assert_allclose(ours, ref, atol=0.004)  # the grid's spacing bounds the reference's error


def test_segment_distance_against_bruteforce():
    s = np.linspace(0, 1, 801)
    for case in range(40):
        p0, p1, q0, q1 = RNG.normal(size=(4, 3))
        if case % 10 == 0:
            q1 = q0 + (p1 - p0) * 0.7  # parallel
        if case % 10 == 1:
            p1 = p0  # a point
        a = p0 + s[:, None] * (p1 - p0)
        b = q0 + s[:, None] * (q1 - q0)
        ref = np.linalg.norm(a[:, None] - b[None], axis=-1).min()
        ours = float(C.segment_distance(*(jnp.asarray(x, jnp.float32) for x in (p0, p1, q0, q1))))
        assert ours <= ref + 1e-5 and ours >= ref - 0.01 * (np.linalg.norm(p1 - p0) + np.linalg.norm(q1 - q0))


def _world_model(spheres: np.ndarray, radii: np.ndarray, obstacles: dict) -> mujoco.MjModel:
    """An MJCF of world-fixed geoms: the robot spheres at their world centres, then the obstacles."""
    geoms = [
        f'<geom type="sphere" pos="{" ".join(map(str, c))}" size="{r}"/>' for c, r in zip(spheres, radii, strict=True)
    ]
    for box in obstacles["boxes"]:
        geoms.append(f'<geom type="box" pos="{" ".join(map(str, box[:3]))}" size="{" ".join(map(str, box[3:]))}"/>')
    for sph in obstacles["spheres"]:
        geoms.append(f'<geom type="sphere" pos="{" ".join(map(str, sph[:3]))}" size="{sph[3]}"/>')
    for cap in obstacles["capsules"]:
        geoms.append(f'<geom type="capsule" fromto="{" ".join(map(str, cap[:6]))}" size="{cap[6]}"/>')
    return mujoco.MjModel.from_xml_string(f"<mujoco><worldbody>{''.join(geoms)}</worldbody></mujoco>")


def test_obstacle_distances_against_mujoco():
    """Our sphere-to-primitive signed distances equal MuJoCo's mj_geomDistance on the same geometry."""
    obstacles = {
        "boxes": np.array([[0.5, 0.0, 0.4, 0.05, 0.3, 0.05], [0.3, 0.3, 0.2, 0.1, 0.1, 0.2]]),
        "spheres": np.array([[0.4, -0.3, 0.5, 0.08]]),
        "capsules": np.array([[0.2, -0.4, 0.0, 0.6, -0.2, 0.8, 0.03]]),
    }
    ob = C.Obstacles.make(obstacles["boxes"], obstacles["spheres"], obstacles["capsules"])
    radii = C.robot_spheres().radius
    for q in random_q(6):
        centres = np.asarray(C.sphere_centres(jnp.asarray(q)), np.float64)
        ours = np.asarray(C.obstacle_distances(jnp.asarray(q), ob))
        m = _world_model(centres, radii, obstacles)
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        n = len(radii)
        ref = np.array(
            [min(mujoco.mj_geomDistance(m, d, i, j, 10.0, None) for j in range(n, m.ngeom)) for i in range(n)]
        )
        np.testing.assert_allclose(ours, ref, atol=2e-4)


def test_self_distances_against_mujoco(mj):
    """Capsule-pair distances of the self-collision check equal mj_geomDistance on the Panda model."""
    model, data = mj
    names = [c[4] for c in C.robot_capsules()]
    pairs = C.robot_spheres().self_pairs
    ids = [(model.geom(names[i]).id, model.geom(names[j]).id) for i, j in pairs]
    for q in random_q(8):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        ref = np.array([mujoco.mj_geomDistance(model, data, a, b, 10.0, None) for a, b in ids])
        ours = np.asarray(C.self_distances(jnp.asarray(q)))
        np.testing.assert_allclose(ours, ref, atol=2e-4)


def test_self_pairs_are_the_ones_that_can_collide():
    """Pairs left out never come within 1 cm over fresh random configurations (or always overlap)."""
    model = C.robot_spheres()
    listed = {tuple(p) for p in model.self_pairs.tolist()}
    n = len(model.capsule_radius)
    i, j = np.triu_indices(n, k=1)
    non_adjacent = np.abs(model.capsule_frame[i] - model.capsule_frame[j]) >= 2
    left_out = [(a, b) for a, b in zip(i[non_adjacent], j[non_adjacent], strict=True) if (a, b) not in listed]
    a, b = np.array(left_out).T
    ends = np.asarray(jax.jit(jax.vmap(C.capsule_ends))(random_q(20000, np.random.default_rng(11))))
    gap = np.asarray(jax.jit(C.segment_distance)(ends[:, a, 0], ends[:, a, 1], ends[:, b, 0], ends[:, b, 1]))
    gap = gap - model.capsule_radius[a] - model.capsule_radius[b]
    structural = (model.capsule_frame[a] == 0) & (model.capsule_frame[b] == 2)
    assert np.all(gap[:, structural] < 0)  # the base and link2 always overlap: not a collision
    assert gap[:, ~structural].min() > 0.01
    assert all(abs(int(model.capsule_frame[x]) - int(model.capsule_frame[y])) >= 2 for x, y in listed)


def test_home_is_free_and_floor_counts():
    home = jnp.asarray(panda.HOME, jnp.float32)
    assert not bool(C.in_collision(home, C.Obstacles.make(floor=0.0)))
    assert bool(C.in_collision(home, C.Obstacles.make(floor=0.45)))  # the hand is below 0.45 m
    box_at_gripper = np.r_[np.asarray(panda.gripper_pose(home).pos), 0.02, 0.02, 0.02]
    assert bool(C.in_collision(home, C.Obstacles.make(boxes=box_at_gripper)))


def test_edge_check_finds_a_collision_between_free_ends():
    """An edge whose ends are free but whose middle passes through a box is caught; the dense check agrees."""
    home = np.asarray(panda.HOME, np.float32)
    q0, q1 = home.copy(), home.copy()
    q0[0], q1[0] = -0.8, 0.8  # swing joint 1 across the front
    g = np.asarray(panda.gripper_pose(jnp.asarray(home)).pos)
    ob = C.Obstacles.make(boxes=np.r_[g, 0.03, 0.03, 0.03])
    assert not bool(C.in_collision(jnp.asarray(q0), ob)) and not bool(C.in_collision(jnp.asarray(q1), ob))
    assert bool(C.edge_in_collision(jnp.asarray(q0), jnp.asarray(q1), ob, resolution=0.05, max_samples=64))
    far = C.Obstacles.make(boxes=np.r_[-g[0], g[1], g[2], 0.03, 0.03, 0.03])
    assert not bool(C.edge_in_collision(jnp.asarray(q0), jnp.asarray(q1), far, resolution=0.05, max_samples=64))
    dense = jax.vmap(lambda t: C.in_collision(jnp.asarray(q0 + t * (q1 - q0)), ob))(jnp.linspace(0, 1, 1001))
    assert bool(jnp.any(dense))
