"""Occupancy maps for the grid planner: ASCII files and ROS map_server maps, resampled to planning cells.

ASCII (`.txt`, `.map`): one text line a row, `#` occupied, `.` free (also `S`/`G`, free cells that
mark a start and a goal, returned in `Map.marks`); every row the same length; its cells are the
planning cells (`cell` m, default 0.25).

ROS map_server (`.yaml`): `image` (PGM, P5 or P2, read here; PNG needs Pillow), `resolution` (m a
pixel), `origin` [x, y, yaw], `negate`, `occupied_thresh`, `free_thresh` (and `mode: trinary`, the
default; `scale` and `raw` are refused). A pixel's occupancy is p = (255 - v) / 255 (v / 255 with
`negate: 1`): occupied above occupied_thresh, free below free_thresh, unknown between. Resampled to
`cell` m: a planning cell is occupied when any pixel in it is occupied or (with `unknown_occupied`,
the default) unknown; cells are taken from the image's top-left corner, and a partial last row or
column of cells is kept.
"""

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import yaml


class MapError(ValueError):
    """A map that cannot be read; the message is one line."""


class Map(NamedTuple):
    occupied: np.ndarray  # [H, W] bool, planning cells; row 0 is the map's top
    cell: float  # m per planning cell
    origin: tuple[float, float]  # (x, y) of the bottom-left corner of cell (H - 1, 0), m
    marks: dict  # "S" / "G" -> (row, col) where an ASCII map marks them


def load(path: str | Path, cell: float = 0.25, unknown_occupied: bool = True) -> Map:
    path = Path(path)
    if not path.is_file():
        raise MapError(f"map file {path} does not exist")
    if path.suffix in (".yaml", ".yml"):
        return load_ros(path, cell, unknown_occupied)
    if path.suffix in (".txt", ".map", ""):
        return load_ascii(path, cell)
    raise MapError(f"map {path}: unknown format '{path.suffix}'; use an ASCII .txt/.map or a ROS .yaml")


def load_ascii(path: Path, cell: float = 0.25) -> Map:
    lines = [line.rstrip("\n").rstrip("\r") for line in Path(path).read_text().splitlines()]
    lines = [line for line in lines if line.strip()]
    if not lines:
        raise MapError(f"map {path} is empty")
    width = len(lines[0])
    marks = {}
    for r, line in enumerate(lines):
        if len(line) != width:
            raise MapError(f"map {path}: row {r} has {len(line)} cells, row 0 has {width}; rows must be equally long")
        bad = set(line) - set("#.SG")
        if bad:
            raise MapError(f"map {path}: row {r} holds {sorted(bad)}; allowed: '#' occupied, '.' free, 'S', 'G'")
        for mark in "SG":
            if mark in line:
                marks[mark] = (r, line.index(mark))
    occupied = np.array([[ch == "#" for ch in line] for line in lines], bool)
    return Map(occupied, cell, (0.0, 0.0), marks)


def read_pgm(path: Path) -> np.ndarray:
    data = Path(path).read_bytes()
    tokens, pos = [], 0
    while len(tokens) < 4:  # magic, width, height, maxval; comments start with '#'
        while pos < len(data) and data[pos : pos + 1].isspace():
            pos += 1
        if data[pos : pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while end < len(data) and not data[end : end + 1].isspace():
            end += 1
        tokens.append(data[pos:end].decode("ascii", "replace"))
        pos = end
    magic, (w, h, maxval) = tokens[0], (int(t) for t in tokens[1:4])
    if magic == "P5":
        pos += 1  # a single whitespace after maxval
        dtype = np.uint8 if maxval < 256 else np.dtype(">u2")
        pixels = np.frombuffer(data, dtype, count=w * h, offset=pos)
    elif magic == "P2":
        pixels = np.array(data[pos:].split()[: w * h], int)
    else:
        raise MapError(f"{path}: not a PGM image (magic {magic!r}; P5 or P2 allowed)")
    if pixels.size != w * h:
        raise MapError(f"{path}: holds {pixels.size} pixels, its header says {w} x {h}")
    return (pixels.reshape(h, w).astype(float) * (255.0 / maxval)).round()


def load_ros(path: Path, cell: float = 0.25, unknown_occupied: bool = True) -> Map:
    try:
        meta = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as e:
        raise MapError(f"map {path}: not YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(meta, dict):
        raise MapError(f"map {path}: a ROS map YAML is a mapping with image, resolution, origin, ...")
    for key in ("image", "resolution", "origin", "occupied_thresh", "free_thresh"):
        if key not in meta:
            raise MapError(f"map {path}: key '{key}' is missing (needs image, resolution, origin, thresholds)")
    mode = meta.get("mode", "trinary")
    if mode != "trinary":
        raise MapError(f"map {path}: mode '{mode}' is not supported; allowed: trinary")

    def number(key: str, value=None) -> float:
        value = meta[key] if value is None else value
        try:
            if isinstance(value, bool):
                raise TypeError
            out = float(value)
        except (TypeError, ValueError):
            raise MapError(f"map {path}: {key} must be a number, got {value!r}") from None
        if not math.isfinite(out):
            raise MapError(f"map {path}: {key} must be a finite number, got {value!r}")
        return out

    origin = meta["origin"]
    if not isinstance(origin, list) or len(origin) < 2:
        raise MapError(f"map {path}: origin must be a list [x, y, yaw], got {origin!r}")
    ox, oy = number("origin", origin[0]), number("origin", origin[1])
    thresholds = number("occupied_thresh"), number("free_thresh")
    if not all(0.0 <= t <= 1.0 for t in thresholds):
        raise MapError(f"map {path}: occupied_thresh and free_thresh must be in [0, 1], got {thresholds}")
    if meta.get("negate", 0) not in (0, 1, True, False):
        raise MapError(f"map {path}: negate must be 0 or 1, got {meta['negate']!r}")
    resolution = number("resolution")
    if resolution <= 0 or cell < resolution:
        raise MapError(f"map {path}: resolution {resolution} m must be > 0 and at most the planning cell {cell} m")
    image = Path(path).parent / str(meta["image"])
    if not image.is_file():
        raise MapError(f"map {path}: image {image} does not exist")
    if image.suffix.lower() == ".pgm":
        pixels = read_pgm(image)
    elif image.suffix.lower() == ".png":
        try:
            from PIL import Image
        except ImportError:
            raise MapError("PNG maps need Pillow: pip install pillow (or convert the image to PGM)") from None
        pixels = np.asarray(Image.open(image).convert("L"), float)
    else:
        raise MapError(f"map {path}: image {image.name} is neither PGM nor PNG")
    p = pixels / 255.0 if int(meta.get("negate", 0)) else (255.0 - pixels) / 255.0
    occupied = p > thresholds[0]
    unknown = ~occupied & ~(p < thresholds[1])
    blocked = occupied | (unknown & unknown_occupied)
    k = cell / resolution
    if abs(k - round(k)) > 1e-6:
        raise MapError(f"map {path}: the planning cell {cell} m is not a whole number of {resolution} m pixels")
    k = int(round(k))
    h, w = blocked.shape
    rows, cols = math.ceil(h / k), math.ceil(w / k)
    padded = np.zeros((rows * k, cols * k), bool)
    padded[:h, :w] = blocked
    cells = padded.reshape(rows, k, cols, k).any(axis=(1, 3))
    # the image's bottom-left pixel sits at `origin`; cell (rows - 1, 0) starts there as well when
    # the height is a multiple of k, otherwise the top-aligned cells reach below it
    return Map(cells, cell, (ox, oy - (rows * k - h) * resolution), {})


def cell_center(m: Map, rc: tuple[int, int]) -> tuple[float, float]:
    """World (x, y) of a cell's centre, m."""
    h = m.occupied.shape[0]
    return (m.origin[0] + (rc[1] + 0.5) * m.cell, m.origin[1] + (h - 1 - rc[0] + 0.5) * m.cell)


def world_to_cell(m: Map, xy: tuple[float, float]) -> tuple[int, int]:
    r, c = world_to_cells(m, xy)
    return int(r), int(c)


def disc_hits(m: Map, occupied: np.ndarray, xy, radius: float) -> np.ndarray:
    """Whether a disc of `radius` m centred at each point `xy` [..., 2] (world m) touches an occupied
    cell of `occupied` [H, W], or of a map a lane, `occupied` [N, H, W] with `xy` [N, ..., 2]. A map
    marks its obstacles; beyond its edge nothing is drawn, so nothing is hit there (the planner keeps
    the centre inside the map).

    Exact for a disc against squares: a cell is touched when its square's nearest point to the centre
    lies within `radius` (touching counts). `radius=0` is the cell the point lies in."""
    xy = np.asarray(xy, float)
    occupied = np.asarray(occupied, bool)
    h, w = occupied.shape[-2:]
    k = int(math.ceil(radius / m.cell)) + 1
    lane = 0  # one map for every point, or lane n's points look at lane n's map
    if occupied.ndim == 3:
        if xy.shape[0] != occupied.shape[0]:
            raise ValueError(f"{occupied.shape[0]} maps for {xy.shape[0]} lanes of points")
        lane = np.arange(xy.shape[0]).reshape((-1,) + (1,) * (xy.ndim - 2))
    padded = np.pad(occupied.reshape((-1, h, w)), [(0, 0), (k, k), (k, k)], constant_values=False)
    u = (xy[..., 0] - m.origin[0]) / m.cell  # columns from the map's left edge
    v = (xy[..., 1] - m.origin[1]) / m.cell  # rows from the map's bottom edge
    c0, b0 = np.floor(u).astype(int), np.floor(v).astype(int)
    hit = np.zeros(xy.shape[:-1], bool)
    for db in range(-k, k + 1):
        for dc in range(-k, k + 1):
            c, b = c0 + dc, b0 + db
            dx = np.maximum(np.maximum(c - u, u - (c + 1)), 0.0)
            dy = np.maximum(np.maximum(b - v, v - (b + 1)), 0.0)
            near = np.hypot(dx, dy) * m.cell <= radius
            rows = np.clip(h - 1 - b + k, 0, h + 2 * k - 1)
            cols = np.clip(c + k, 0, w + 2 * k - 1)
            hit |= near & padded[lane, rows, cols]
    return hit


def world_to_cells(m: Map, xy) -> np.ndarray:
    """`world_to_cell` of every point of `xy` [..., 2]: (row, col) [..., 2], unclipped (a point off the
    map gets a cell off it)."""
    xy = np.asarray(xy, float)
    h = m.occupied.shape[0]
    rows = h - 1 - np.floor((xy[..., 1] - m.origin[1]) / m.cell).astype(int)
    cols = np.floor((xy[..., 0] - m.origin[0]) / m.cell).astype(int)
    return np.stack([rows, cols], -1)


def inflate(m: Map, occupied: np.ndarray, radius: float) -> np.ndarray:
    """The cells [..., H, W] a disc of `radius` m centred on the cell's centre cannot stand in: the
    occupied cells and the cells near them (batched over leading axes). Planning on it keeps a round
    robot's whole footprint clear at every cell it plans through (a 0.185 m base on 0.25 m cells: an
    occupied cell closes its eight neighbours). From a cell's centre the nearest point of the cell
    (dr, dc) away lies at hypot(max(|dr| - 1/2, 0), max(|dc| - 1/2, 0)) cells, so inflation is the
    union of the map shifted by every offset within the radius (`disc_hits` at the centres, exactly)."""
    occupied = np.asarray(occupied, bool)
    h, w = occupied.shape[-2:]
    k = int(math.ceil(radius / m.cell)) + 1
    padded = np.pad(occupied, [(0, 0)] * (occupied.ndim - 2) + [(k, k), (k, k)])
    out = np.zeros_like(occupied)
    for dr in range(-k, k + 1):
        for dc in range(-k, k + 1):
            if math.hypot(max(abs(dr) - 0.5, 0.0), max(abs(dc) - 0.5, 0.0)) * m.cell <= radius:
                out |= padded[..., k + dr : k + dr + h, k + dc : k + dc + w]
    return out


def reachable(blocked: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """The cells [H, W] connected to `start` through free cells by one-cell moves (4-neighbourhood)."""
    h, w = blocked.shape
    seen = np.zeros((h, w), bool)
    if blocked[start]:
        return seen
    seen[start] = True
    frontier = [start]
    while frontier:
        nxt = []
        for r, c in frontier:
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= rr < h and 0 <= cc < w and not seen[rr, cc] and not blocked[rr, cc]:
                    seen[rr, cc] = True
                    nxt.append((rr, cc))
        frontier = nxt
    return seen
