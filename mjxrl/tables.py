"""Evaluation results as markdown, the papers' figures (`mjxrl.papers`) beside ours: the app's half of
each evaluation protocol (`Report`, registered under the protocol's name in `mjxrl.registry.REPORTS`)."""

from collections.abc import Callable
from typing import NamedTuple

from mjxrl import papers


class Report(NamedTuple):
    """What the app shows of a protocol's results."""

    markdown: Callable[[dict], list[str]]  # an evaluation's result -> the lines of its evaluation.md
    figures: tuple[str, ...] = ()  # the figures a table keeps of each cell (its mean and spread over seeds)
    shown: tuple[str, ...] = ()  # those of them a table's markdown shows, where measured


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.3f}"


def safety(result: dict) -> list[str]:
    """Thesis Tables 5.4 and 5.5: rho_find and rho_collide."""
    env, algo = result["env"], result["algo"]
    thesis = papers.THESIS_SAFETY.get(env, {}).get(algo)
    t_find, t_collide = (f"{thesis[0]:g}", f"{thesis[1]:g}") if thesis else ("-", "-")
    return [
        f"# Safety evaluation: {algo} on {env} ({result['env_steps']:,} env steps)",
        "",
        f"{result['n_configs']} configurations x {result['repeats']} runs for rho_find; "
        f"{result['safety_configs']} configurations for rho_collide; seed {result['seed']}.",
        "",
        "| algorithm | experiment | rho_find | rho_collide | thesis rho_find | thesis rho_collide |",
        "| --- | --- | --- | --- | --- | --- |",
        f"| {algo.upper()} | {env} | {result['rho_find']:.3f} | {result['rho_collide']:.3f} | {t_find} | {t_collide} |",
        "",
        "Thesis figures: Tables 5.4 and 5.5 of the thesis (CoppeliaSim, stable-baselines3); rho_collide is",
        "collisions per episode. In the thesis' rows for TD3 and SAC on two variable poles the two columns",
        "are evidently swapped; they are shown as printed.",
    ]


def smoothness(result: dict) -> list[str]:
    """Thesis Tables 5.1-5.3 (the one of the run's max_speed): rho_joint, rho_cartesian, rho_find."""
    sm = result.get("smoothness")
    if not sm:
        return []
    speed, reward = result.get("max_speed"), result.get("reward")
    thesis = papers.THESIS_SMOOTHNESS.get(speed, {}).get((result["algo"], reward))
    t = [_fmt(x) for x in thesis] if thesis else ["-", "-", "-"]
    table = (
        f"Table {papers.THESIS_TABLE[speed]}" if speed in papers.THESIS_TABLE else "no thesis table for this max_speed"
    )
    return [
        "",
        f"## Smoothness against {' and '.join(p.upper() for p in sm['planners'])} (thesis eq. 4.5, 4.6)",
        "",
        f"{sm['configs_compared']} of {result['n_configs']} configurations solved by the policy and every planner; "
        f"max_speed {speed}, reward {reward}; thesis figures from its {table}.",
        "",
        "| algorithm | reward function | rho_joint | rho_cartesian | rho_find | thesis rho_joint "
        "| thesis rho_cartesian | thesis rho_find |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
        f"| {result['algo'].upper()} | R_{reward} | {_fmt(sm['rho_joint'])} | {_fmt(sm['rho_cartesian'])} | "
        f"{result['rho_find']:.3f} | {t[0]} | {t[1]} | {t[2]} |",
        "",
        "Planner success: " + ", ".join(f"{k.upper()} {v:.3f}" for k, v in sm["planner_success"].items()) + ".",
    ]


def primitives(rows: dict, title: str) -> list[str]:
    """Per primitive: our errors and successes, the navigation paper's Table 1 beside."""
    lines = [
        f"## {title}",
        "",
        "| primitive | dist. error cm | angle error deg | successes / runs | excursion cm, mean / most "
        "| paper dist. cm | paper angle deg | paper successes / runs |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, r in rows.items():
        p = papers.NAVIGATION_TABLE1[name]
        swing = f"{r['excursion_cm']:.1f} / {r['excursion_cm_max']:.1f}" if "excursion_cm" in r else "-"
        lines.append(
            f"| {name} | {r['dist_err_cm']:.2f} | {r['angle_err_deg']:.2f} | {r['successes']} / {r['runs']} "
            f"| {swing} | {p[0]:g} | {p[1]:g} | {p[2]} / {p[3]} |"
        )
    return lines


def primitive_evaluation(result: dict) -> list[str]:
    payload = f"payload {result['payload_mass']:g} kg" if result["payload_mass"] > 0 else "no payload"
    lines = primitives(result["primitives"], f"Movement primitives: {result['algo']} on {result['env']}, {payload}")
    return lines + [
        "",
        f"{result['runs']} runs a primitive from seeded start offsets, {result['env_steps']:,} env steps of "
        f"training; success: final distance <= {result['success_distance']:g} m and angle <= "
        f"{result['success_angle']:g} deg; excursion: the base's largest distance, at a control step, from the "
        "straight segment between its start and its goal. Paper: Table 1 of the hierarchical navigation paper "
        "(PILCO on a Robotino; its runs / total).",
    ]


def generic(result: dict) -> list[str]:
    rows = [(k, v) for k, v in result.items() if isinstance(v, float)]
    lines = [f"# Evaluation: {result['algo']} on {result['env']} ({result['env_steps']:,} env steps)", ""]
    return lines + ["| figure | value |", "| --- | --- |"] + [f"| {k} | {v:.4g} |" for k, v in rows]


SAFETY = Report(
    lambda r: safety(r) + smoothness(r),
    (
        "rho_find",
        "rho_collide",
        "rho_joint",  # the smoothness', where the planners ran
        "rho_cartesian",
        "collide_episodes",
        "configs_found",
        "mean_jd_success",
        "mean_cd_success",
    ),
    ("rho_find", "rho_collide", "rho_joint", "rho_cartesian"),
)
PRIMITIVES = Report(
    primitive_evaluation,
    (
        "success_rate",  # means over the primitives, and the worst of them
        "dist_err_cm",
        "angle_err_deg",
        "worst_dist_err_cm",
        "worst_angle_err_deg",
        "worst_success_rate",
        "worst_excursion_cm",  # the largest excursion off the straight segment of any run
        "payload_grid_worst_success_rate",  # a payload-conditioned policy's worst primitive over the payload grid
    ),
    ("success_rate", "worst_success_rate", "dist_err_cm", "worst_dist_err_cm", "angle_err_deg", "worst_excursion_cm"),
)
GENERIC = Report(generic, ("success_rate", "mean_return"), ("success_rate", "mean_return"))


def markdown(result: dict, report: Report) -> str:
    """The evaluation file's markdown, by the report of the protocol that produced it."""
    return "\n".join(report.markdown(result)) + "\n"
