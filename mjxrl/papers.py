"""The papers' reference figures, as printed, in one place (see `papers/` of the mission).

The thesis: panda-arm-rl-vs-planners-thesis (CoppeliaSim, stable-baselines3). The navigation paper:
hrl-omni-robot-navigation (PILCO on a Festo Robotino).
"""

import numpy as np

# Thesis, Tables 5.4 and 5.5 (rho_find, rho_collide). Its last two rows (TD3 and SAC on two variable
# poles) print the columns swapped (rho_find 24.784 and 26.491, a fraction above 1; the text: "all
# three algorithms failed"); they are read here in the table's column order, rho_find first.
THESIS_SAFETY = {
    "panda_cuboid": {"ddpg": (1.0, 0.119), "td3": (1.0, 0.178), "sac": (1.0, 0.236)},
    "panda_pole": {"ddpg": (0.291, 5.837), "td3": (0.279, 5.578), "sac": (0.016, 6.902)},
    "panda_wall": {"ddpg": (0.251, 14.654), "td3": (0.035, 14.592), "sac": (0.287, 12.473)},
    "panda_stick": {"ddpg": (0.073, 7.795), "td3": (0.077, 6.435), "sac": (0.213, 11.192)},
    "panda_poles": {"ddpg": (0.045, 21.144), "td3": (0.141, 24.784), "sac": (0.085, 26.491)},
}


# Thesis Tables 5.1 (max_speed 0.2), 5.2 (1.0) and 5.3 (0.1): (rho_joint, rho_cartesian, rho_find)
# per algorithm and reward function; two rho_find entries printed as "0.1.0" in Table 5.2 read 1.0.
THESIS_SMOOTHNESS = {
    0.2: {
        ("ddpg", "const"): (0.325, 0.742, 0.995),
        ("td3", "const"): (0.366, 0.744, 1.0),
        ("sac", "const"): (0.449, 0.787, 1.0),
        ("ppo", "const"): (0.212, 0.659, 0.513),
        ("ddpg", "joint"): (0.397, 0.771, 0.965),
        ("td3", "joint"): (0.419, 0.755, 1.0),
        ("sac", "joint"): (0.394, 0.743, 0.999),
        ("ppo", "joint"): (0.121, 0.447, 0.359),
        ("ddpg", "orient"): (0.320, 0.747, 0.998),
        ("td3", "orient"): (0.333, 0.731, 1.0),
        ("sac", "orient"): (0.414, 0.752, 0.997),
        ("ppo", "orient"): (0.159, 0.622, 0.266),
        ("ddpg", "cartes"): (0.341, 0.766, 0.996),
        ("td3", "cartes"): (0.374, 0.764, 1.0),
        ("sac", "cartes"): (0.448, 0.757, 1.0),
        ("ppo", "cartes"): (0.100, 0.292, 0.002),
    },
    1.0: {
        ("ddpg", "const"): (0.321, 0.4914, 0.9878),
        ("td3", "const"): (0.216, 0.617, 1.0),
        ("sac", "const"): (0.281, 0.562, 0.994),
        ("ppo", "const"): (0.143, 0.462, 0.9972),
        ("ddpg", "joint"): (0.255, 0.478, 1.0),
        ("td3", "joint"): (0.271, 0.524, 1.0),
        ("sac", "joint"): (0.285, 0.476, 0.985),
        ("ppo", "joint"): (0.163, 0.622, 0.999),
        ("ddpg", "orient"): (0.274, 0.524, 1.0),
        ("td3", "orient"): (0.298, 0.486, 1.0),
        ("sac", "orient"): (0.277, 0.483, 1.0),
        ("ppo", "orient"): (0.120, 0.371, 0.83),
        ("ddpg", "cartes"): (0.284, 0.494, 0.997),
        ("td3", "cartes"): (0.269, 0.529, 1.0),
        ("sac", "cartes"): (0.295, 0.489, 1.0),
        ("ppo", "cartes"): (0.168, 0.678, 1.0),
    },
    0.1: {
        ("ddpg", "joint"): (0.338, 0.821, 0.8246),
        ("td3", "joint"): (0.349, 0.846, 0.998),
        ("sac", "joint"): (0.379, 0.912, 1.0),
    },
}
THESIS_TABLE = {0.2: "5.1", 1.0: "5.2", 0.1: "5.3"}


# The hierarchical navigation paper's Table 1 (PILCO on the Robotino): per primitive the mean distance
# error (cm), the mean angle error (deg), successful runs and runs.
NAVIGATION_TABLE1 = {
    "forward_1m": (1.7, 0.42, 3, 3),
    "backward_1m": (1.48, 0.57, 1, 1),
    "right_1m": (2.97, 0.0, 1, 1),
    "left_1m": (2.28, 1.2, 1, 1),
    "forward_25cm": (2.49, 0.90, 3, 3),
    "backward_25cm": (0.98, 0.23, 1, 1),
    "right_25cm": (3.13, 0.8, 1, 1),
    "left_25cm": (1.0, 0.8, 1, 2),
}
# The same paper's planning times: value iteration of a 1000-cell map, and an online policy update (s).
NAVIGATION_VI = {"solve_1000_cells_s": 2.5, "update_s": 0.15}


def _safety(env: str, algo: str, env_config) -> dict:  # thesis Tables 5.4 / 5.5, by scene and algorithm
    figures = THESIS_SAFETY.get(env, {}).get(algo)
    return dict(zip(("rho_find", "rho_collide"), figures, strict=True)) if figures else {}


def _smoothness(env: str, algo: str, env_config) -> dict:  # thesis Tables 5.1-5.3, by speed, algorithm, reward
    figures = THESIS_SMOOTHNESS.get(env_config.max_speed, {}).get((algo, env_config.reward))
    return dict(zip(("rho_joint", "rho_cartesian", "rho_find"), figures, strict=True)) if figures else {}


def _primitives(env: str, algo: str, env_config) -> dict:  # the navigation paper's Table 1, over its primitives
    rows = NAVIGATION_TABLE1.values()
    return {
        "dist_err_cm": float(np.mean([r[0] for r in rows])),
        "angle_err_deg": float(np.mean([r[1] for r in rows])),
        "worst_dist_err_cm": max(r[0] for r in rows),
        "success_rate": sum(r[2] for r in rows) / sum(r[3] for r in rows),
    }


# A table's `paper` -> (env name, algo name, env config) -> the paper's figures of that cell
CELL_FIGURES = {"safety": _safety, "smoothness": _smoothness, "primitives": _primitives}
