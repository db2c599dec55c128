"""Writes `office.pgm`, the ROS map_server image of `office.yaml`: python envs/omni/maps/make_office.py

An office of 10 m x 7.5 m at 0.05 m a pixel (40 x 30 planning cells of 0.25 m): four rooms above a
corridor and four below, walls 0.1 m thick, doors 0.75 m wide (three cells: the Robotino's 0.37 m
disc passes with its centre on the middle cell), desks and cabinets kept three cells from each other
and the walls on one side at least, so that the whole free space is one region for the base.
Outside the building is unknown (grey), as a scan leaves it. Deterministic: no randomness.
"""

from pathlib import Path

import numpy as np

PX = 5  # pixels per 0.25 m cell
ROWS, COLS = 30, 40
FREE, WALL, UNKNOWN = 254, 0, 205


def draw() -> np.ndarray:
    img = np.full((ROWS * PX, COLS * PX), FREE, np.uint8)

    def block(r0, c0, r1, c1):  # cells [r0, r1) x [c0, c1), filled
        img[r0 * PX : r1 * PX, c0 * PX : c1 * PX] = WALL

    def hwall(r, c0, c1):  # a 0.1 m wall along the middle of cell row r, cells [c0, c1)
        img[r * PX + 2 : r * PX + 4, c0 * PX : c1 * PX] = WALL

    def vwall(c, r0, r1):
        img[r0 * PX : r1 * PX, c * PX + 2 : c * PX + 4] = WALL

    for r in (0, 10, 19, 29):
        hwall(r, 0, COLS)
    for c in (0, 39):
        vwall(c, 0, ROWS)
    for c in (10, 20, 30):  # room walls above and below the corridor
        vwall(c, 0, 11)
        vwall(c, 19, 30)
    # doors, three cells wide: rooms to the corridor, and two between rooms
    for c in (4, 14, 24, 34):
        img[10 * PX : 11 * PX, c * PX : (c + 3) * PX] = FREE
        img[19 * PX : 20 * PX, (c + 1) * PX : (c + 4) * PX] = FREE
    img[4 * PX : 7 * PX, 20 * PX : 21 * PX] = FREE  # top rooms 2 and 3
    img[23 * PX : 26 * PX, 10 * PX : 11 * PX] = FREE  # bottom rooms 5 and 6
    # furniture: desks against the outer walls and cabinets in the rooms, a pillar in the corridor
    for c in (3, 13, 23, 33):
        block(1, c, 3, c + 4)  # desks along the top wall
        block(27, c, 29, c + 4)  # and along the bottom wall
    block(6, 7, 8, 9)  # cabinets
    block(6, 24, 8, 26)
    block(22, 14, 24, 16)
    block(23, 32, 25, 34)
    block(14, 19, 16, 21)  # the corridor's pillar
    outside = np.full((img.shape[0] + 2 * PX, img.shape[1] + 2 * PX), UNKNOWN, np.uint8)  # one cell of unknown around
    outside[PX:-PX, PX:-PX] = img
    return outside


def write(path: Path) -> None:
    img = draw()
    h, w = img.shape
    path.write_bytes(f"P5\n# mjxrl office map (envs/omni/maps/make_office.py)\n{w} {h}\n255\n".encode() + img.tobytes())


if __name__ == "__main__":
    write(Path(__file__).with_name("office.pgm"))
