"""The omni base's footprint against an occupancy map: a disc checked exactly against the cells' squares."""

import re
from pathlib import Path

import numpy as np
import pytest

from planners import maps
from robots import omni

ROOT = Path(__file__).resolve().parents[1]


def test_the_base_radius_is_the_models_chassis():
    xml = (ROOT / "robots" / "omni.xml").read_text()
    size = re.search(r'name="chassis" type="cylinder" size="([\d.]+)', xml).group(1)
    assert float(size) == omni.BASE_RADIUS


def test_disc_hits_agrees_with_points_sampled_over_the_disc():
    rng = np.random.default_rng(3)
    occupied = rng.random((6, 7)) < 0.25
    m = maps.Map(occupied, 0.25, (-0.3, 0.4), {})
    xy = rng.uniform([-0.5, 0.2], [1.6, 2.1], size=(300, 2))
    radius = 0.185
    # independent: the cells under points spread over the disc (rings and angles), inside the map only
    angles = np.linspace(0, 2 * np.pi, 721)[:-1]
    rings = np.linspace(0, 1, 41)

    def sampled(r):
        pts = xy[:, None, None, :] + r * rings[None, :, None, None] * np.stack([np.cos(angles), np.sin(angles)], -1)
        pts = pts.reshape(len(xy), -1, 2)
        h, w = occupied.shape
        out = []
        for p in pts:
            cells = np.array([maps.world_to_cell(m, q) for q in p])
            ok = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
            out.append(occupied[cells[ok, 0], cells[ok, 1]].any())
        return np.array(out)

    hits = maps.disc_hits(m, occupied, xy, radius)
    assert (sampled(radius * 0.995) <= hits).all()  # a sample inside the disc on an occupied cell is a hit
    assert (hits <= sampled(radius * 1.005)).all()  # and every hit has such a sample just beyond
    assert 0.2 < hits.mean() < 0.9


def test_inflation_closes_the_cells_a_disc_at_their_centre_would_touch():
    occupied = np.zeros((7, 7), bool)
    occupied[3, 3] = True
    m = maps.Map(occupied, 0.25, (0.0, 0.0), {})
    # by hand: a neighbour's square is 0.125 m away, a diagonal one 0.177 m, two cells 0.375 m,
    # a knight's move 0.395 m, two diagonal 0.530 m
    only = occupied.copy()
    box = np.zeros_like(occupied)
    box[2:5, 2:5] = True
    plus = np.zeros_like(occupied)
    plus[1:6, 1:6] = True
    plus[[1, 1, 5, 5], [1, 5, 1, 5]] = False
    np.testing.assert_array_equal(maps.inflate(m, occupied, 0.0), only)
    np.testing.assert_array_equal(maps.inflate(m, occupied, 0.1), only)
    np.testing.assert_array_equal(maps.inflate(m, occupied, omni.BASE_RADIUS), box)
    np.testing.assert_array_equal(maps.inflate(m, occupied, 0.3), box)
    np.testing.assert_array_equal(maps.inflate(m, occupied, 0.4), plus)


def test_inflation_is_the_disc_at_every_cell_centre_batched():
    rng = np.random.default_rng(5)
    maps_ = rng.random((3, 9, 11)) < 0.15
    m = maps.Map(maps_[0], 0.25, (0.4, -0.2), {})
    h, w = maps_.shape[1:]
    centres = np.array([[maps.cell_center(m, (r, c)) for c in range(w)] for r in range(h)])
    batched = maps.inflate(m, maps_, omni.BASE_RADIUS)
    for k in range(3):
        np.testing.assert_array_equal(batched[k], maps.disc_hits(m, maps_[k], centres, omni.BASE_RADIUS))


def test_disc_hits_with_a_map_a_lane_is_each_lane_alone():
    rng = np.random.default_rng(7)
    lanes = rng.random((4, 9, 11)) < 0.2
    m = maps.Map(lanes[0], 0.25, (0.4, -0.2), {})
    xy = rng.uniform([0.2, -0.4], [3.3, 2.2], (4, 13, 2))  # some points off the map
    batched = maps.disc_hits(m, lanes, xy, omni.BASE_RADIUS)
    for k in range(4):
        np.testing.assert_array_equal(batched[k], maps.disc_hits(m, lanes[k], xy[k], omni.BASE_RADIUS))
    cells = maps.world_to_cells(m, xy)
    assert cells.tolist() == [[list(maps.world_to_cell(m, p)) for p in lane] for lane in xy]


def test_reachable_follows_free_cells_only():
    blocked = np.zeros((4, 5), bool)
    blocked[:, 2] = True
    seen = maps.reachable(blocked, (0, 0))
    assert seen[:, :2].all() and not seen[:, 2:].any()
    blocked[3, 2] = False
    assert maps.reachable(blocked, (0, 0))[0, 4]
    assert not maps.reachable(blocked, (0, 2)).any()  # a blocked start reaches nothing


@pytest.mark.parametrize("name", ["lab.txt", "office.yaml"])
def test_the_shipped_maps_are_one_region_for_the_base(name):
    m = maps.load(ROOT / "envs" / "omni" / "maps" / name)
    blocked = maps.inflate(m, m.occupied, omni.BASE_RADIUS)
    start = tuple(np.argwhere(~blocked)[0])
    assert maps.reachable(blocked, start).sum() == (~blocked).sum()
