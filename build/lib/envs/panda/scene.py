"""Obstacle scenes for the Panda: a list of primitives, fixed or sampled per episode, read from YAML.

A scene file (built-in ones in `envs/panda/scenes/`; select one with `env.scene=NAME`, or your own
with `env.scene=path/to/scene.yaml`):

    floor: true                       # the plane z = 0 is an obstacle (for links 1..7 and the hand)
    target: {low: [x, y, z], high: [x, y, z]}   # optional: targets are drawn inside this box only
    obstacles:
      - {type: box, center: [0.45, 0.0, [0.15, 0.40]], size: [0.04, 0.60, 0.04]}
      - {type: sphere, center: [0.5, 0.3, 0.4], radius: 0.05}
      - {type: capsule, from: [0.4, -0.3, 0.0], to: [0.4, -0.3, 0.6], radius: 0.03}

Units are metres in the robot's base frame. Boxes are axis-aligned, `size` their full edge lengths
(the thesis' cuboids: position and edge lengths). Any number may be a pair `[low, high]`: it is then
drawn uniformly for every episode, and every such variable is part of the observation, in the order
of the file. Files are read with `yaml.safe_load`: a scene is data, never code.
"""

import dataclasses
import functools
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from robots.collision import Obstacles

SCENE_DIR = Path(__file__).with_name("scenes")
# per kind: (field, width) in file order; boxes are stored as centre and half extents
FIELDS = {
    "box": (("center", 3), ("size", 3)),
    "sphere": (("center", 3), ("radius", 1)),
    "capsule": (("from", 3), ("to", 3), ("radius", 1)),
}
KINDS = ("box", "sphere", "capsule")


def builtin_scenes() -> list[str]:
    return ["none", *sorted(p.stem for p in SCENE_DIR.glob("*.yaml"))]


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """A parsed scene: per kind, the low and high bound of every parameter (equal when fixed)."""

    name: str
    low: dict  # kind -> [K, P] float32
    high: dict
    floor: bool
    target_low: np.ndarray | None  # [3]
    target_high: np.ndarray | None
    variables: tuple[str, ...]  # names of the sampled parameters, the observation's order
    order: np.ndarray  # sample() gathers variables kind by kind; this re-orders them to the file's order

    @property
    def num_variables(self) -> int:
        return len(self.variables)

    def counts(self) -> tuple[int, ...]:
        """Obstacle rows per kind (boxes, spheres, capsules)."""
        return tuple(int(self.low[k].shape[0]) for k in KINDS)

    def arrays(self, counts: tuple[int, ...] | None = None, variables: int | None = None) -> "SceneArrays":
        """The scene as data (`sample_arrays` draws from it): its bounds padded to `counts` rows per
        kind with `Obstacles.pad`'s far-away rows, its observed parameters to `variables` slots (zeros),
        so that scenes of one program share array shapes (default: the scene's own counts)."""
        counts = self.counts() if counts is None else tuple(counts)
        variables = self.num_variables if variables is None else variables
        if any(c < own for c, own in zip(counts, self.counts(), strict=True)) or variables < self.num_variables:
            raise ValueError(
                f"scene {self.name} has {self.counts()} obstacle rows and {self.num_variables} observed parameters; "
                f"it cannot be padded to {counts} and {variables}"
            )
        names = dict(zip(KINDS, ("boxes", "spheres", "capsules"), strict=True))
        low = Obstacles(*(Obstacles.pad(self.low[k], names[k], c) for k, c in zip(KINDS, counts, strict=True)), 0.0)
        high = Obstacles(*(Obstacles.pad(self.high[k], names[k], c) for k, c in zip(KINDS, counts, strict=True)), 0.0)
        # the observed parameters: their places in the flat vector of every kind's rows, in file order
        offsets = np.cumsum([0, *(c * low[i].shape[1] for i, c in enumerate(counts))])
        gathered = [
            int(offsets[i] + r * low[i].shape[1] + col)
            for i, kind in enumerate(KINDS)
            for r, col in zip(*np.nonzero(self.low[kind] != self.high[kind]), strict=True)
        ]
        index = np.zeros(variables, np.int32)
        index[: self.num_variables] = np.asarray(gathered, np.int32)[self.order]
        region = self.target_low is not None
        return SceneArrays(
            low=low._replace(floor=np.float32(0.0 if self.floor else -np.inf)),
            high=high._replace(floor=np.float32(0.0 if self.floor else -np.inf)),
            observed=index,
            observed_valid=np.arange(variables) < self.num_variables,
            target_low=self.target_low if region else np.full(3, -np.inf, np.float32),
            target_high=self.target_high if region else np.full(3, np.inf, np.float32),
            region=np.bool_(region),
        )

    def sample(self, key: jax.Array) -> tuple[Obstacles, jax.Array]:
        """The obstacles of one episode and the vector of its sampled parameters `[num_variables]`."""
        return sample_arrays(self.arrays(), key)


class SceneArrays(NamedTuple):
    """A scene as arrays (a pytree; a traced value of the reach env, so that scenes are lanes of one
    program): per kind the bounds of every parameter (`Obstacles` of low and high bounds; the floor
    height in both), the observed parameters as indices into the flat vector of all rows (`observed`,
    padding slots marked off in `observed_valid`), and the target region (`region` false: none)."""

    low: Obstacles
    high: Obstacles
    observed: np.ndarray  # [V] int32
    observed_valid: np.ndarray  # [V] bool
    target_low: np.ndarray  # [3]
    target_high: np.ndarray  # [3]
    region: np.ndarray  # [] bool


def sample_arrays(scene: SceneArrays, key: jax.Array) -> tuple[Obstacles, jax.Array]:
    """The obstacles of one episode of `scene` and its observed parameters `[V]` (zeros in padding
    slots). Row r of a kind draws from its own key, so padding a scene leaves its draws unchanged."""
    keys = jax.random.split(key, len(KINDS))
    params = []
    for k, low, high in zip(keys, scene.low[:3], scene.high[:3], strict=True):
        low, high = jnp.asarray(low), jnp.asarray(high)
        rows = [jax.random.uniform(jax.random.fold_in(k, j), low.shape[1:]) for j in range(low.shape[0])]
        u = jnp.stack(rows) if rows else jnp.zeros(low.shape, jnp.float32)
        params.append(low + (high - low) * u)
    flat = jnp.concatenate([p.reshape(-1) for p in params])
    observed = jnp.where(jnp.asarray(scene.observed_valid), flat[jnp.asarray(scene.observed)], 0.0)
    floor = jnp.asarray(scene.low.floor, jnp.float32)
    return Obstacles(params[0], params[1], params[2], floor), observed.astype(jnp.float32)


def _number(x, where: str) -> tuple[float, float]:
    if isinstance(x, bool):
        raise ValueError(f"{where} must be a number or a [low, high] pair, got {x!r}")
    if isinstance(x, int | float):
        return float(x), float(x)
    if isinstance(x, list) and len(x) == 2 and all(isinstance(v, int | float) and not isinstance(v, bool) for v in x):
        if x[0] > x[1]:
            raise ValueError(f"{where}: low {x[0]} is above high {x[1]}")
        return float(x[0]), float(x[1])
    raise ValueError(f"{where} must be a number or a [low, high] pair, got {x!r}")


def parse(data, name: str) -> Scene:
    """A Scene from the YAML structure `data`; ValueError with one line on anything wrong."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ValueError(f"scene {name}: expected a mapping with keys floor, target, obstacles")
    unknown = sorted(set(data) - {"floor", "target", "obstacles"})
    if unknown:
        raise ValueError(f"scene {name}: unknown key '{unknown[0]}'; allowed: floor, target, obstacles")
    floor = data.get("floor", True)
    if not isinstance(floor, bool):
        raise ValueError(f"scene {name}: floor must be true or false, got {floor!r}")
    rows = {k: ([], []) for k in KINDS}
    variables, var_slots = [], []  # var_slots: (kind, row, column) in file order
    obstacles = data.get("obstacles") or []
    if not isinstance(obstacles, list):
        raise ValueError(f"scene {name}: obstacles must be a list")
    for i, ob in enumerate(obstacles):
        where = f"scene {name}, obstacle {i}"
        if not isinstance(ob, dict) or ob.get("type") not in FIELDS:
            raise ValueError(f"{where}: needs type box, sphere or capsule")
        kind = ob["type"]
        fields = FIELDS[kind]
        extra = sorted(set(ob) - {"type"} - {f for f, _ in fields})
        missing = [f for f, _ in fields if f not in ob]
        if extra or missing:
            allowed = ", ".join(f for f, _ in fields)
            raise ValueError(f"{where}: a {kind} takes exactly {allowed}")
        low, high, row = [], [], len(rows[kind][0])
        for field, width in fields:
            values = ob[field] if width > 1 else [ob[field]]
            if not isinstance(values, list) or len(values) != width:
                raise ValueError(f"{where}: {field} needs {width} numbers, got {ob[field]!r}")
            for axis, x in enumerate(values):
                lo, hi = _number(x, f"{where}, {field}[{axis}]" if width > 1 else f"{where}, {field}")
                if field in ("size", "radius") and lo <= 0:
                    raise ValueError(f"{where}: {field} must be > 0, got {lo}")
                scale = 0.5 if field == "size" else 1.0
                if lo != hi:
                    variables.append(f"{kind}{row}.{field}" + (f"[{axis}]" if width > 1 else ""))
                    var_slots.append((kind, row, len(low)))
                low.append(lo * scale)
                high.append(hi * scale)
        rows[kind][0].append(low)
        rows[kind][1].append(high)
    width = {k: sum(w for _, w in FIELDS[k]) for k in KINDS}
    low = {k: np.asarray(rows[k][0], np.float32).reshape(-1, width[k]) for k in KINDS}
    high = {k: np.asarray(rows[k][1], np.float32).reshape(-1, width[k]) for k in KINDS}
    target_low = target_high = None
    if "target" in data:
        t = data["target"]
        ok = isinstance(t, dict) and set(t) == {"low", "high"}
        ok = ok and all(isinstance(t[k], list) and len(t[k]) == 3 for k in ("low", "high"))
        if not ok:
            raise ValueError(f"scene {name}: target needs low: [x, y, z] and high: [x, y, z]")
        target_low, target_high = np.asarray(t["low"], np.float32), np.asarray(t["high"], np.float32)
        if np.any(target_low > target_high):
            raise ValueError(f"scene {name}: target low {t['low']} is above high {t['high']}")
    gathered = [
        (kind, int(r), int(c)) for kind in KINDS for r, c in zip(*np.nonzero(low[kind] != high[kind]), strict=True)
    ]
    order = np.array([gathered.index(slot) for slot in var_slots], np.int32)
    return Scene(name, low, high, floor, target_low, target_high, tuple(variables), order)


def load(name_or_path: str) -> Scene:
    """A built-in scene by name (`none`, `cuboid`, ...) or a scene file by path; a file is parsed once
    a process while it stays unchanged (a config check, its env and a sweep's cells share the parse)."""
    if name_or_path == "none":
        return parse({"floor": True}, "none")
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        if name_or_path not in builtin_scenes():
            known = ", ".join(builtin_scenes())
            raise ValueError(f"env.scene must be a built-in scene ({known}) or a .yaml file, got {name_or_path!r}")
        path = SCENE_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        raise ValueError(f"env.scene: no scene file at {path}")
    return _load_file(str(path.resolve()), path.stat().st_mtime_ns)


@functools.lru_cache(maxsize=64)
def _load_file(path: str, mtime_ns: int) -> Scene:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"env.scene: {path} is not valid YAML ({str(e).splitlines()[0]})") from None
    return parse(data, path.stem)
