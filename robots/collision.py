"""The one collision model of mjxrl: the Panda as spheres, obstacles as boxes, spheres and capsules.

Envs (collision penalty, termination, observation), the safety evaluation and the planners all
call these functions, so learning and planning are judged by the same rule.

Robot. Each capsule of `robots/panda.xml` is covered by spheres along its axis: n centres at a
spacing delta <= 0.75 r and radius R = sqrt(r^2 + (delta / 2)^2), which contains the whole capsule
(R >= r covers the caps; between two centres the union of the spheres is at least r wide). The
cover is conservative by at most 7 % of a capsule's radius. Sphere centres are fixed in the link
frames and moved by the same fused forward kinematics as `robots.panda`, so everything here
works on raw joint vectors `q: [7]` without MJX data; batch with `jax.vmap`.

Obstacles. `Obstacles(boxes [Kb, 6], spheres [Ks, 4], capsules [Kc, 7], floor [])`: axis-aligned
boxes (centre, half extents), spheres (centre, radius), capsules (end points, radius) and a floor
height (`-inf` for none). Signed distances are exact for each sphere of the robot against each
primitive: negative inside.

Self collision is checked on the MJCF's capsules themselves (exact segment-to-segment distances)
for the pairs of `SELF_PAIRS`.
"""

from functools import cache
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from robots import panda

# Robot frames: 0 = link0 (the base, the world frame), 1..7 = links 1..7, 8 = hand.
NUM_FRAMES = 9
FRAME_NAMES = ("link0", "link1", "link2", "link3", "link4", "link5", "link6", "link7", "hand")
SPACING = 0.75  # sphere spacing along a capsule, as a fraction of its radius
FLOOR_FRAMES_FROM = 1  # the floor is checked for frames >= 1 (the base stands on it)


class Obstacles(NamedTuple):
    """Primitive obstacles, one array per kind (any may have zero rows); a pytree."""

    boxes: jax.Array  # [Kb, 6]: centre (3), half extents (3), m
    spheres: jax.Array  # [Ks, 4]: centre (3), radius
    capsules: jax.Array  # [Kc, 7]: end point a (3), end point b (3), radius
    floor: jax.Array  # []: height of the floor plane (z), -inf for none

    @staticmethod
    def make(boxes=(), spheres=(), capsules=(), floor=-np.inf) -> "Obstacles":
        def rows(x, width):
            return jnp.asarray(np.reshape(np.asarray(x, np.float32), (-1, width)))

        return Obstacles(rows(boxes, 6), rows(spheres, 4), rows(capsules, 7), jnp.asarray(floor, jnp.float32))

    # Padding: a row that stands for no obstacle is a tiny one far from any robot, so that obstacle
    # sets of different counts share array shapes (one program) and the padding never collides.
    FAR = 100.0
    PAD = {
        "boxes": (FAR, FAR, FAR, 0.01, 0.01, 0.01),
        "spheres": (FAR, FAR, FAR, 0.01),
        "capsules": (FAR, FAR, FAR, FAR, FAR, FAR + 0.1, 0.01),
    }

    @staticmethod
    def pad(rows: np.ndarray, kind: str, count: int) -> np.ndarray:
        """`rows` [K, W] of `kind` padded to `count` rows with the far-away padding row."""
        rows = np.asarray(rows, np.float32).reshape(-1, len(Obstacles.PAD[kind]))
        return np.concatenate([rows, np.tile(np.float32(Obstacles.PAD[kind]), (count - rows.shape[0], 1))])

    @staticmethod
    def real(rows: np.ndarray) -> np.ndarray:
        """The rows of one kind that are obstacles, not padding (NumPy, on the host)."""
        rows = np.asarray(rows)
        return rows[np.abs(rows[:, :3]).max(axis=1) < Obstacles.FAR / 2] if rows.size else rows


class RobotSpheres(NamedTuple):
    """The collision model of the Panda (NumPy constants): a sphere cover and the capsules."""

    frame: np.ndarray  # [S] robot frame of each sphere
    local: np.ndarray  # [S, 3] centre in its frame, m
    radius: np.ndarray  # [S]
    capsule: np.ndarray  # [S] index of the capsule it covers
    capsule_frame: np.ndarray  # [C] robot frame of each capsule
    capsule_ends: np.ndarray  # [C, 2, 3] end points in its frame
    capsule_radius: np.ndarray  # [C]
    self_pairs: np.ndarray  # [P, 2] capsule index pairs checked for self collision


def _capsule_spheres(a: np.ndarray, b: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    length = float(np.linalg.norm(b - a))
    n = max(2, int(np.ceil(length / (SPACING * r))) + 1)
    delta = length / (n - 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return a + t * (b - a), np.full(n, np.sqrt(r * r + (delta / 2) ** 2))


def robot_capsules() -> list[tuple[int, np.ndarray, np.ndarray, float, str]]:
    """(frame, end a, end b, radius, name) of each capsule of the Panda MJCF, in its link frame."""
    model = mujoco.MjModel.from_xml_path(str(panda.MODEL_PATH))
    capsules = []
    for g in range(model.ngeom):
        body = model.body(model.geom_bodyid[g]).name
        if body not in FRAME_NAMES:
            continue
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_CAPSULE:
            raise ValueError(f"robot geom {model.geom(g).name} is not a capsule")
        axis = np.zeros(3)
        mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, 1.0]), model.geom_quat[g])
        half = model.geom_size[g, 1] * axis
        pos = model.geom_pos[g]
        radius = float(model.geom_size[g, 0])
        capsules.append((FRAME_NAMES.index(body), pos - half, pos + half, radius, model.geom(g).name))
    return capsules


@cache
def robot_spheres() -> RobotSpheres:
    """The sphere cover, built once from the MJCF's capsules."""
    capsules = robot_capsules()
    names = [c[4] for c in capsules]
    frame, local, radius, capsule = [], [], [], []
    for i, (f, a, b, r, _) in enumerate(capsules):
        centres, radii = _capsule_spheres(a, b, r)
        frame += [f] * len(radii)
        local.append(centres)
        radius.append(radii)
        capsule += [i] * len(radii)
    model = RobotSpheres(
        frame=np.array(frame),
        local=np.concatenate(local),
        radius=np.concatenate(radius),
        capsule=np.array(capsule),
        capsule_frame=np.array([c[0] for c in capsules]),
        capsule_ends=np.array([[c[1], c[2]] for c in capsules]),
        capsule_radius=np.array([c[3] for c in capsules]),
        self_pairs=np.array([[names.index(a), names.index(b)] for a, b in SELF_PAIRS]),
    )
    return model


# Capsule pairs checked for self collision (MoveIt's practice, as in an SRDF): pairs on links that
# are not adjacent in the chain, less those overlapping in every configuration (the base with link2)
# and those that never come within 3 cm of each other over 100 000 uniformly random configurations
# within the joint limits. tests/test_collision.py re-samples both claims.
SELF_PAIRS = (
    *(("link0_c", b) for b in ("link3_c", "link5_c", "link5_c2", "link6_c", "link6_c2", "link7_c")),
    *(("link0_c", b) for b in ("hand_c", "finger_left_c", "finger_right_c")),
    *(("link1_c", b) for b in ("link3_c", "link5_c", "link5_c2", "link6_c", "link6_c2", "link7_c")),
    *(("link1_c", b) for b in ("hand_c", "finger_left_c", "finger_right_c")),
    *(("link2_c", b) for b in ("link5_c", "link5_c2", "link6_c", "link6_c2", "link7_c")),
    *(("link2_c", b) for b in ("hand_c", "finger_left_c", "finger_right_c")),
    *(("link3_c", b) for b in ("link5_c2", "hand_c", "finger_left_c", "finger_right_c")),
    *(("link5_c", b) for b in ("link7_c", "hand_c", "finger_left_c", "finger_right_c")),
    ("link5_c2", "link7_c"),
    ("link5_c2", "hand_c"),
)


def _dot(x: jax.Array, y: jax.Array) -> jax.Array:
    return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1] + x[..., 2] * y[..., 2]


def segment_distance(p0: jax.Array, p1: jax.Array, q0: jax.Array, q1: jax.Array) -> jax.Array:
    """Exact distance between segments p0-p1 and q0-q1 (`[..., 3]` each), also when parallel or points.

    Closest points as in Ericson, Real-Time Collision Detection (2005), section 5.1.9, written
    without branches: the clamped parameter of one segment, then the other's, then the first again.
    """
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = _dot(d1, d1), _dot(d2, d2), _dot(d2, r)
    c, b = _dot(d1, r), _dot(d1, d2)
    eps = 1e-12
    denom = a * e - b * b
    s = jnp.where(denom > eps * jnp.maximum(a * e, eps), jnp.clip((b * f - c * e) / jnp.maximum(denom, eps), 0, 1), 0.0)
    t = jnp.where(e > eps, (b * s + f) / jnp.maximum(e, eps), 0.0)
    t_clamped = jnp.clip(t, 0.0, 1.0)
    s = jnp.where(t == t_clamped, s, jnp.where(a > eps, jnp.clip((b * t_clamped - c) / jnp.maximum(a, eps), 0, 1), 0.0))
    gap = (p0 + s[..., None] * d1) - (q0 + t_clamped[..., None] * d2)
    return jnp.sqrt(_dot(gap, gap))


def _frames(q: jax.Array):
    """(rotation, position) of the 9 robot frames as nested lists of scalar arrays."""
    chain = panda._chain(q)
    eye = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    c, s = float(np.cos(panda.HAND_YAW)), float(np.sin(panda.HAND_YAW))
    hand = panda._compose(*chain[7], [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], [0.0, 0.0, 0.0])
    return [(eye, [0.0, 0.0, 0.0]), *chain[:7], hand]


def _point_scalars(q: jax.Array, frame: np.ndarray, local: np.ndarray) -> list[list]:
    """World coordinates of points `local [N, 3]` fixed in robot frames `frame [N]`: N lists of 3 scalars.

    Written on scalars like the kinematics (no gathers, no small matrix products), so a whole
    collision check compiles into a few fused elementwise kernels.
    """
    frames = _frames(q)
    out = []
    for f, p in zip(frame, local, strict=True):
        rot, pos = frames[int(f)]
        xyz = [panda._sum(pos[k], *(panda._mul(rot[k][m], float(p[m])) for m in range(3))) for k in range(3)]
        out.append([jnp.broadcast_to(jnp.asarray(x, q.dtype), q.shape[:-1]) for x in xyz])
    return out


def _transform(q: jax.Array, frame: np.ndarray, local: np.ndarray) -> jax.Array:
    """World positions [N, 3] of points `local [N, 3]` fixed in robot frames `frame [N]`."""
    return jnp.stack([jnp.stack(p, axis=-1) for p in _point_scalars(q, frame, local)], axis=-2)


def capsule_ends(q: jax.Array) -> jax.Array:
    """World end points [C, 2, 3] of the robot's capsules (the MJCF's geoms) for joints `q: [7]`."""
    model = robot_spheres()
    return _transform(q, np.repeat(model.capsule_frame, 2), model.capsule_ends.reshape(-1, 3)).reshape(-1, 2, 3)


def sphere_centres(q: jax.Array) -> jax.Array:
    """World centres [S, 3] of the robot's spheres for joints `q: [7]` (order of `robot_spheres()`)."""
    model = robot_spheres()
    return _transform(q, model.frame, model.local)


# ---------------------------------------------------------------------------------------------
# Signed distances of points to primitives (negative inside), `p: [..., 3]`.


def box_sdf(p: jax.Array, box: jax.Array) -> jax.Array:
    """Exact signed distance of points `p [..., 3]` to axis-aligned boxes `box [6]`."""
    d = jnp.abs(p - box[:3]) - box[3:]
    outside = jnp.linalg.norm(jnp.maximum(d, 0.0), axis=-1)
    return outside + jnp.minimum(jnp.max(d, axis=-1), 0.0)


def sphere_sdf(p: jax.Array, sphere: jax.Array) -> jax.Array:
    return jnp.linalg.norm(p - sphere[:3], axis=-1) - sphere[3]


def capsule_sdf(p: jax.Array, capsule: jax.Array) -> jax.Array:
    a, b, r = capsule[:3], capsule[3:6], capsule[6]
    ab = b - a
    t = jnp.clip(jnp.sum((p - a) * ab, axis=-1) / jnp.maximum(jnp.dot(ab, ab), 1e-12), 0.0, 1.0)
    return jnp.linalg.norm(p - (a + t[..., None] * ab), axis=-1) - r


def point_distance(p: jax.Array, obstacles: Obstacles) -> jax.Array:
    """Signed distance of points `p [..., 3]` to the nearest obstacle (floor included), +inf for none."""
    inf = jnp.full(p.shape[:-1], jnp.inf, p.dtype)
    parts = [inf, p[..., 2] - obstacles.floor]
    for rows, sdf in ((obstacles.boxes, box_sdf), (obstacles.spheres, sphere_sdf), (obstacles.capsules, capsule_sdf)):
        if rows.shape[0]:
            parts.append(jnp.min(jax.vmap(lambda row, sdf=sdf: sdf(p, row))(rows), axis=0))
    return jnp.min(jnp.stack(parts), axis=0)


# ---------------------------------------------------------------------------------------------
# The robot against obstacles and itself.


# The two checks are jitted so that a process traces each once per shape, however many programs
# (a training chunk, evaluations, planners) contain them; inside a jitted program XLA inlines them.
@jax.jit
def obstacle_distances(q: jax.Array, obstacles: Obstacles) -> jax.Array:
    """Signed distance [S] of each robot sphere to the nearest obstacle (the floor only for frames >= 1)."""
    spheres = robot_spheres()
    centres = sphere_centres(q)
    radius = jnp.asarray(spheres.radius, q.dtype)
    floor_ok = jnp.asarray(spheres.frame >= FLOOR_FRAMES_FROM)
    no_floor = obstacles._replace(floor=jnp.asarray(-jnp.inf, q.dtype))
    d = point_distance(centres, no_floor)
    d = jnp.where(floor_ok, jnp.minimum(d, centres[:, 2] - obstacles.floor), d)
    return d - radius


@jax.jit
def self_distances(q: jax.Array) -> jax.Array:
    """Signed distance [P] of each checked self-collision capsule pair (`robot_spheres().self_pairs`)."""
    model = robot_spheres()
    ends = capsule_ends(q)
    i, j = model.self_pairs[:, 0], model.self_pairs[:, 1]
    gap = segment_distance(ends[i, 0], ends[i, 1], ends[j, 0], ends[j, 1])
    return gap - jnp.asarray(model.capsule_radius[i] + model.capsule_radius[j], q.dtype)


def frame_clearances(q: jax.Array, obstacles: Obstacles) -> jax.Array:
    """Smallest signed distance [9] of each robot frame's spheres to the obstacles."""
    frames = jnp.asarray(robot_spheres().frame)
    d = obstacle_distances(q, obstacles)
    return jnp.stack([jnp.min(jnp.where(frames == f, d, jnp.inf)) for f in range(NUM_FRAMES)])


def nearest(q: jax.Array, obstacles: Obstacles, self_collision: bool = True) -> tuple[jax.Array, jax.Array]:
    """(the smallest signed distance of the robot to the obstacles, `clearance`: that and, optionally,
    the smallest to itself), for a caller that needs the obstacles' part too."""
    near = jnp.min(obstacle_distances(q, obstacles))
    return near, (jnp.minimum(near, jnp.min(self_distances(q))) if self_collision else near)


def clearance(q: jax.Array, obstacles: Obstacles, self_collision: bool = True) -> jax.Array:
    """The smallest signed distance of the robot to the obstacles and (optionally) to itself."""
    return nearest(q, obstacles, self_collision)[1]


def in_collision(q: jax.Array, obstacles: Obstacles, margin: float = 0.0, self_collision: bool = True) -> jax.Array:
    """True when the robot at `q` is closer than `margin` to an obstacle or to itself."""
    return clearance(q, obstacles, self_collision) < margin


def edge_in_collision(
    q0: jax.Array,
    q1: jax.Array,
    obstacles: Obstacles,
    resolution: float = 0.05,
    max_samples: int = 64,
    margin: float = 0.0,
) -> jax.Array:
    """True when the straight joint-space edge q0 -> q1 collides at some interpolated configuration.

    The edge is checked at `ceil(max_k |q1_k - q0_k| / resolution) + 1` evenly spaced configurations
    (both ends included), at most `max_samples`; `resolution` is in rad. Edges longer than
    `resolution * (max_samples - 1)` are checked more coarsely than `resolution`, so choose
    `max_samples` for the longest edge a planner makes.
    """
    needed = jnp.clip(jnp.ceil(jnp.max(jnp.abs(q1 - q0)) / resolution), 1, max_samples - 1)
    k = jnp.arange(max_samples, dtype=q0.dtype)
    t = jnp.minimum(k / needed, 1.0)
    qs = q0 + t[:, None] * (q1 - q0)
    hits = jax.vmap(lambda q: in_collision(q, obstacles, margin))(qs)
    return jnp.any(hits & (k <= needed))
