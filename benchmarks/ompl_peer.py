"""The OMPL side of the planner benchmark: OMPL's planners on our problems and collision model.

The state validity checker is the shared collision model (same spheres, capsules, self pairs,
margin) compiled with numba for one configuration at a time: about a hundred times faster than the
same model in NumPy (262 us a state) or a jitted JAX call (174 us, mostly dispatch), so OMPL is
measured with the fastest Python-reachable checker we have. Edges are checked by OMPL's discrete
motion validator at the same resolution as ours (Euclidean, in rad); goals are our IK goal
configurations (`ob.GoalStates`); paths are simplified by OMPL's `PathSimplifier`.

Runs in worker processes without JAX: everything a worker needs is plain NumPy (`model_constants`).
"""

import ctypes
import math
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

try:
    import numba

    CHECKER = "numba"
except ImportError:  # then the same model in C (peer/checker.c, built with the system's cc), else NumPy

    class numba:  # noqa: N801  (stands in for the module: njit leaves functions as they are)
        @staticmethod
        def njit(**_):
            return lambda f: f

    CHECKER = "c" if shutil.which("cc") else "numpy"


def _c_library():
    source = Path(__file__).resolve().parent / "peer" / "checker.c"
    lib = Path(tempfile.gettempdir()) / f"mjxrl_checker_{os.getpid()}.so"
    subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", str(lib), str(source), "-lm"], check=True)
    return ctypes.CDLL(str(lib))


# OMPL's PRM grows its roadmap in a second thread, which dead-locks on a Python validity checker in
# the 2.0.1 bindings (solve() keeps the GIL); LazyPRM is not bound. So the peers are RRT and RRTConnect.
PLANNERS = ("rrt", "rrtc")


@numba.njit(cache=True)
def _frames(q, dh_a, dh_d, dh_alpha, hand_yaw):
    frames = np.zeros((9, 4, 4))
    t = np.eye(4)
    frames[0] = t
    link = np.zeros((4, 4))
    for i in range(8):
        theta = q[i] if i < 7 else 0.0
        ca, sa, ct, st = math.cos(dh_alpha[i]), math.sin(dh_alpha[i]), math.cos(theta), math.sin(theta)
        link[:] = 0.0
        link[0, 0], link[0, 1], link[0, 3] = ct, -st, dh_a[i]
        link[1, 0], link[1, 1], link[1, 2], link[1, 3] = ca * st, ca * ct, -sa, -sa * dh_d[i]
        link[2, 0], link[2, 1], link[2, 2], link[2, 3] = sa * st, sa * ct, ca, ca * dh_d[i]
        link[3, 3] = 1.0
        t = _matmul4(t, link)
        if i < 7:
            frames[i + 1] = t
    yaw = np.eye(4)
    c, s = math.cos(hand_yaw), math.sin(hand_yaw)
    yaw[0, 0], yaw[0, 1], yaw[1, 0], yaw[1, 1] = c, -s, s, c
    frames[8] = _matmul4(t, yaw)
    return frames


@numba.njit(cache=True)
def _matmul4(a, b):
    out = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for k in range(4):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc
    return out


@numba.njit(cache=True)
def _apply(f, x, out):
    for i in range(3):
        out[i] = f[i, 0] * x[0] + f[i, 1] * x[1] + f[i, 2] * x[2] + f[i, 3]


@numba.njit(cache=True)
def _segment_distance(p0, p1, q0, q1):
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = np.dot(d1, d1), np.dot(d2, d2), np.dot(d2, r)
    c, b = np.dot(d1, r), np.dot(d1, d2)
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-12 * max(a * e, 1e-12) else 0.0
    t = (b * s + f) / e if e > 1e-12 else 0.0
    tc = min(max(t, 0.0), 1.0)
    if t != tc:
        s = min(max((b * tc - c) / a, 0.0), 1.0) if a > 1e-12 else 0.0
    diff = p0 + s * d1 - (q0 + tc * d2)
    return math.sqrt(np.dot(diff, diff))


@numba.njit(cache=True)
def in_collision(
    q,
    boxes,
    floor,
    margin,
    frame,
    local,
    radius,
    cap_frame,
    cap_ends,
    cap_radius,
    pairs,
    dh_a,
    dh_d,
    dh_alpha,
    hand_yaw,
    floor_from,
):
    """The shared collision model for one configuration `q: [7]` (float64)."""
    frames = _frames(q, dh_a, dh_d, dh_alpha, hand_yaw)
    c = np.zeros(3)
    for s in range(frame.shape[0]):
        _apply(frames[frame[s]], local[s], c)
        dist = 1e9
        for k in range(boxes.shape[0]):
            out = 0.0
            inside = -1e9
            for j in range(3):
                d = abs(c[j] - boxes[k, j]) - boxes[k, 3 + j]
                out += max(d, 0.0) ** 2
                inside = max(inside, d)
            dist = min(dist, math.sqrt(out) + min(inside, 0.0))
        if frame[s] >= floor_from:
            dist = min(dist, c[2] - floor)
        if dist - radius[s] < margin:
            return True
    ends = np.zeros((cap_frame.shape[0], 2, 3))
    for k in range(cap_frame.shape[0]):
        for e in range(2):
            _apply(frames[cap_frame[k]], cap_ends[k, e], ends[k, e])
    for p in range(pairs.shape[0]):
        i, j = pairs[p, 0], pairs[p, 1]
        if _segment_distance(ends[i, 0], ends[i, 1], ends[j, 0], ends[j, 1]) - cap_radius[i] - cap_radius[j] < margin:
            return True
    return False


def checker(model: dict, boxes: np.ndarray, floor: float, margin: float):
    """`valid(q) -> bool` on the shared model, compiled; `floor` -inf for none."""
    m = model
    args = (
        np.asarray(boxes, np.float64).reshape(-1, 6),
        float(floor) if np.isfinite(floor) else -1e9,
        float(margin),
        m["frame"].astype(np.int64),
        m["local"].astype(np.float64),
        m["radius"].astype(np.float64),
        m["capsule_frame"].astype(np.int64),
        m["capsule_ends"].astype(np.float64),
        m["capsule_radius"].astype(np.float64),
        m["self_pairs"].astype(np.int64),
        m["dh_a"],
        m["dh_d"],
        m["dh_alpha"],
        float(m["hand_yaw"]),
        int(m["floor_from"]),
    )

    if CHECKER == "c":
        lib = _c_library()
        keep = [np.ascontiguousarray(a) for a in args if isinstance(a, np.ndarray)]  # alive with the closure
        boxes_c, frame_c, local_c, radius_c, capf_c, cape_c, capr_c, pairs_c, dha_c, dhd_c, dhal_c = keep
        ptr = lambda a: a.ctypes.data_as(ctypes.c_void_p)  # noqa: E731
        fixed = (
            ptr(boxes_c),
            boxes_c.shape[0],
            ctypes.c_double(args[1]),
            ctypes.c_double(args[2]),
            ptr(frame_c),
            ptr(local_c),
            ptr(radius_c),
            frame_c.shape[0],
            ptr(capf_c),
            ptr(cape_c),
            ptr(capr_c),
            capf_c.shape[0],
            ptr(pairs_c),
            pairs_c.shape[0],
            ptr(dha_c),
            ptr(dhd_c),
            ptr(dhal_c),
            ctypes.c_double(args[-2]),
            args[-1],
        )
        fn = lib.in_collision
        qbuf = np.zeros(7)

        def valid(q, keep=keep) -> bool:
            qbuf[:] = q
            return not fn(ptr(qbuf), *fixed)

        return valid

    if CHECKER == "numpy":
        from numpy_collision import numpy_in_collision

        def valid(q) -> bool:
            return not numpy_in_collision(np.asarray(q, np.float64)[None], args[0], float(floor), m, margin)[0]

        return valid

    def valid(q) -> bool:
        return not in_collision(np.asarray(q, np.float64), *args)

    return valid


def solve_set(job: dict) -> dict:
    """Solve every problem of `job` with OMPL planner `job['planner']`; per-problem results."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    model, cfg = job["model"], job["config"]
    checker(model, np.zeros((1, 6)), 0.0, 0.0)(np.zeros(7))  # compile before any timing
    out = {"success": [], "seconds": [], "jd": [], "checks": []}
    for p in job["problems"]:
        space = ob.RealVectorStateSpace(7)
        bounds = ob.RealVectorBounds(7)
        for i in range(7):
            bounds.setLow(i, float(job["q_min"][i]))
            bounds.setHigh(i, float(job["q_max"][i]))
        space.setBounds(bounds)
        space.setup()
        ss = og.SimpleSetup(space)
        valid = checker(model, p["boxes"], p["floor"], cfg["margin"])
        calls = [0]

        def state_valid(state, valid=valid, calls=calls):
            calls[0] += 1
            return valid([state[i] for i in range(7)])

        ss.setStateValidityChecker(state_valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(cfg["resolution"] / space.getMaximumExtent())
        start = space.allocState()
        space.copyFromReals(start, [float(x) for x in p["start"]])
        ss.setStartState(start)
        goals = ob.GoalStates(si)
        for g in p["goals"]:
            state = space.allocState()
            space.copyFromReals(state, [float(x) for x in g])
            goals.addState(state)
        ss.setGoal(goals)
        name = job["planner"]
        if name == "rrt":
            planner = og.RRT(si)
            planner.setRange(cfg["step"])
            planner.setGoalBias(cfg["goal_bias"])
        elif name == "rrtc":
            planner = og.RRTConnect(si)
            planner.setRange(cfg["step"])
        else:
            raise ValueError(f"no OMPL peer for planner {name!r}")
        ss.setPlanner(planner)
        tick = time.perf_counter()
        status = ss.solve(job["time_limit"])
        solved = bool(status) and ss.haveExactSolutionPath()
        if solved:
            ss.simplifySolution()
        seconds = time.perf_counter() - tick
        out["success"].append(solved)
        out["seconds"].append(seconds)
        out["jd"].append(ss.getSolutionPath().length() if solved else None)
        out["checks"].append(calls[0])
    return out
