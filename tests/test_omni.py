"""The omni base: drive kinematics, the MJX model against them, payload effects, the primitive task."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.omni.primitive import OmniPrimitive, PrimitiveConfig, off_segment
from robots import omni, omni_model
from robots.omni import PRIMITIVES

R_W, R_B, GEAR = 0.040, 0.132, 16.0  # ../shared/MISSION.md


def mission_rpm(vx, vy, w):
    """The drive model's inverse kinematics as MISSION.md writes it (motor rpm)."""
    k = 60 * GEAR / (2 * np.pi * R_W)
    s = np.sqrt(3) / 2
    return np.array([(-s * vx + vy / 2 + R_B * w) * k, (-vy + R_B * w) * k, (s * vx + vy / 2 + R_B * w) * k])


@pytest.fixture(scope="module")
def env():
    return OmniPrimitive(PrimitiveConfig())


@pytest.fixture(scope="module")
def step(env):
    return jax.jit(env.step)


def test_kinematics_match_the_drive_model_and_invert_exactly():
    rng = np.random.default_rng(0)
    v = rng.uniform(-0.3, 0.3, (50, 3))
    rpm = np.asarray(omni.motor_rpm(jnp.asarray(v)))
    np.testing.assert_allclose(rpm, np.stack([mission_rpm(*x) for x in v]), rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(np.asarray(omni.body_velocity(omni.wheel_speeds(jnp.asarray(v)))), v, atol=1e-6)
    # pure forward motion: wheel 2 stands, wheels 1 and 3 turn opposite ways at sqrt3/2 vx / r_w
    fwd = np.asarray(omni.wheel_speeds(jnp.array([0.2, 0.0, 0.0])))
    np.testing.assert_allclose(fwd, [-np.sqrt(3) / 2 * 0.2 / R_W, 0.0, np.sqrt(3) / 2 * 0.2 / R_W], atol=1e-6)
    # the paper's bound: 827 motor rpm is 5.41 rad/s at the wheel
    assert omni.MAX_WHEEL_SPEED == pytest.approx(827 * 2 * np.pi / 60 / 16)


def test_integrate_matches_a_fine_euler_integration():
    pose, v, t = np.array([0.3, -0.2, 0.7]), np.array([0.1, 0.05, 0.4]), 2.0
    p = pose.copy()
    n = 20000
    for _ in range(n):
        c, s = np.cos(p[2]), np.sin(p[2])
        p = p + t / n * np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])
    np.testing.assert_allclose(np.asarray(omni.integrate(jnp.asarray(pose), jnp.asarray(v), t)), p, atol=1e-4)


def test_wheel_loads_balance_force_and_moment():
    for mass, xy in [(0.0, (0.0, 0.0)), (4.0, (0.1, 0.05)), (3.0, (-0.05, 0.08))]:
        loads = omni_model.wheel_loads(mass, xy)
        wheels = R_B * np.stack([np.cos(np.deg2rad([60, 180, 300])), np.sin(np.deg2rad([60, 180, 300]))], 1)
        total = (11.0 + mass) * 9.81
        assert loads.sum() == pytest.approx(total)
        com = np.array(xy) * mass / (11.0 + mass)
        np.testing.assert_allclose(loads @ wheels, total * com, atol=1e-9)
    np.testing.assert_allclose(omni_model.wheel_loads(0.0, (0, 0)), 11 * 9.81 / 3)
    with pytest.raises(ValueError, match="lifts a wheel"):
        omni_model.build(payload_mass=20.0, payload_xy=(0.3, 0.0))


def test_slow_constant_wheel_speeds_move_the_base_as_the_kinematics_predict(env, step):
    """Tolerance: body velocity within 1.5 % of the kinematics once settled; pose after 3 s within
    1 cm and 1 deg (the motors' response lags the command by about 60 ms)."""
    v = jnp.array([0.05, -0.03, 0.1])
    action = omni.wheel_speeds(v) / omni.MAX_WHEEL_SPEED
    state = env.reset_to(env.problem(jnp.int32(0), jax.random.PRNGKey(0)), jax.random.PRNGKey(0))
    for _ in range(3):
        state = step(state, action)
    q, qv = np.asarray(state.pipeline_state.qpos[:3]), np.asarray(state.pipeline_state.qvel[:3])
    c, s = np.cos(q[2]), np.sin(q[2])
    v_body = np.array([c * qv[0] + s * qv[1], -s * qv[0] + c * qv[1], qv[2]])
    np.testing.assert_allclose(v_body, np.asarray(v), rtol=0.015, atol=2e-4)
    predicted = np.asarray(omni.integrate(jnp.zeros(3), v, 3.0))
    assert np.linalg.norm(q[:2] - predicted[:2]) < 0.01
    assert abs(np.rad2deg(q[2] - predicted[2])) < 1.0
    # a kinematic teleport would match exactly: the physics lags
    assert np.linalg.norm(q[:2] - predicted[:2]) > 1e-3


def test_a_payload_changes_what_the_same_command_does(env, step):
    commands = [jnp.array([-1.0, 0.0, 1.0])] * 2 + [jnp.array([1.0, -1.0, 0.0])] * 2 + [jnp.array([0.0, 1.0, -1.0])]

    def final(e, st):
        state = e.reset_to(e.problem(jnp.int32(0), jax.random.PRNGKey(0)), jax.random.PRNGKey(0))
        for a in commands:
            state = st(state, a)
        return np.asarray(state.pipeline_state.qpos[:3])

    bare = final(env, step)
    loaded_env = OmniPrimitive(PrimitiveConfig(payload_mass=5.0, payload_x=0.1, payload_y=0.05))
    moved_env = OmniPrimitive(PrimitiveConfig(payload_mass=5.0, payload_x=-0.08, payload_y=-0.06))
    loaded, moved = final(loaded_env, jax.jit(loaded_env.step)), final(moved_env, jax.jit(moved_env.step))
    for a, b in [(bare, loaded), (loaded, moved)]:
        assert np.linalg.norm(a[:2] - b[:2]) > 0.005 or abs(a[2] - b[2]) > np.deg2rad(0.5)


def test_reward_observation_and_success_follow_their_definitions(env, step):
    cfg = env.config
    state = env.reset_to(
        env.problem(jnp.int32(list(PRIMITIVES).index("left_1m")), jax.random.PRNGKey(3)), jax.random.PRNGKey(3)
    )
    np.testing.assert_allclose(np.asarray(state.info["goal"]), [0.0, 1.0, 0.0], atol=1e-7)
    np.testing.assert_allclose(np.asarray(state.obs[:3]), [0.0, 1.0, 0.0], atol=1e-6)  # goal 1 m to the left
    assert state.obs[6 + 3 + 3] == 1.0 and float(state.obs[6:14].sum()) == 1.0  # one-hot: left_1m is index 3
    state = step(state, jnp.array([0.6, -0.6, 0.6]))
    q = np.asarray(state.pipeline_state.qpos[:3])
    sq = q[0] ** 2 + (q[1] - 1.0) ** 2 + ((q[2] + np.pi) % (2 * np.pi) - np.pi) ** 2
    assert float(state.reward) == pytest.approx(np.exp(-sq / (2 * cfg.reward_c**2)), rel=1e-5)
    assert float(state.done) == 0.0 and float(state.metrics["success"]) == 0.0
    assert float(state.metrics["dist_err"]) == pytest.approx(np.hypot(q[0], q[1] - 1.0), rel=1e-5)
    # an episode ends after max_steps; success needs the final pose within the tolerances
    for _ in range(cfg.max_steps - 1):
        state = step(state, jnp.zeros(3))
    # judged at the horizon, with the time left observed: the horizon is a termination (no bootstrap)
    assert float(state.done) == 1.0 and float(state.info["truncation"]) == 0.0
    ok = float(state.metrics["dist_err"]) <= cfg.success_distance and float(state.metrics["angle_err"]) <= np.deg2rad(
        cfg.success_angle
    )
    assert float(state.metrics["success"]) == float(ok)


def test_the_path_cost_takes_the_distance_off_the_origin_goal_segment_from_the_reward():
    """With `path_cost`, a step's reward is the paper's less the cost x the base's distance from the
    segment origin-goal, worked out here in NumPy: across the segment within it, from the nearer end
    beyond it."""
    costly = OmniPrimitive(PrimitiveConfig(path_cost=2.0, primitives="right_1m"))
    plain = OmniPrimitive(PrimitiveConfig(primitives="right_1m"))
    problem = costly.problem(jnp.int32(list(PRIMITIVES).index("right_1m")), jax.random.PRNGKey(0))
    a = jnp.array([0.9, 0.2, -0.4])  # drives off the line: forward and turning
    s1 = jax.jit(costly.step)(costly.reset_to(problem, jax.random.PRNGKey(1)), a)
    s0 = jax.jit(plain.step)(plain.reset_to(problem, jax.random.PRNGKey(1)), a)
    x, y = np.asarray(s1.pipeline_state.qpos[:2], np.float64)
    gx, gy = np.asarray(problem["goal"][:2], np.float64)  # (0, -1)
    t = min(max((x * gx + y * gy) / (gx * gx + gy * gy), 0.0), 1.0)
    off = np.hypot(x - t * gx, y - t * gy)
    assert off > 0.01
    assert float(s1.reward) == pytest.approx(float(s0.reward) - 2.0 * off, abs=1e-5)
    goal = jnp.array([0.0, -1.0])
    assert float(off_segment(jnp.array([0.05, -0.5]), goal)) == pytest.approx(0.05, abs=1e-7)  # across
    assert float(off_segment(jnp.array([0.03, 0.04]), goal)) == pytest.approx(0.05, abs=1e-7)  # behind the start
    assert float(off_segment(jnp.array([0.0, -1.2]), goal)) == pytest.approx(0.2, abs=1e-6)  # past the goal


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"primitives": "forward_1m,sideways"}, "env.primitives"),
        ({"ctrl_dt": 0.015}, "multiple of env.sim_dt"),
        ({"payload_mass": 10.0, "payload_x": 0.3}, "lifts a wheel"),
        ({"reward_c": 0.0}, "reward_c"),
        ({"path_cost": -1.0}, "path_cost"),
        ({"payload_max": 5.0, "payload_mass": 2.0}, "payload_mass must be 0"),
        ({"payload_max": 60.0}, "lifts a wheel"),
        ({"payload_max": 5.0, "payload_reach": 0.2}, "payload_reach"),
    ],
)
def test_bad_configs_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PrimitiveConfig(**kwargs)


def test_a_payload_conditioned_env_moves_as_the_env_built_with_its_payload(env, step):
    """The payload drawn per episode is set in the physics: a conditioned episode with 5 kg at (0.10,
    0.05) m ends where the env compiled with that payload does, and one with none where the bare env
    does; the payload is observed."""
    commands = [jnp.array([-1.0, 0.0, 1.0])] * 2 + [jnp.array([1.0, -1.0, 0.0])] * 2 + [jnp.array([0.0, 1.0, -1.0])]
    cond = OmniPrimitive(PrimitiveConfig(payload_max=5.0))
    cond_step = jax.jit(cond.step)

    def final(e, st, problem):
        state = e.reset_to(problem, jax.random.PRNGKey(0))
        for a in commands:
            state = st(state, a)
        return np.asarray(state.pipeline_state.qpos[:3]), state

    built = OmniPrimitive(PrimitiveConfig(payload_mass=5.0, payload_x=0.1, payload_y=0.05))
    problem = built.problem(jnp.int32(0), jax.random.PRNGKey(0))
    expected, _ = final(built, jax.jit(built.step), problem)
    got, state = final(cond, cond_step, {**problem, "payload": jnp.array([5.0, 0.1, 0.05])})
    np.testing.assert_allclose(got, expected, atol=1e-5)
    assert state.obs.shape == (21,)
    np.testing.assert_allclose(np.asarray(state.obs[18:]), [1.0, 0.8, 0.4], atol=1e-6)
    bare, _ = final(env, step, problem)
    none, _ = final(cond, cond_step, {**problem, "payload": jnp.zeros(3)})
    np.testing.assert_allclose(none, bare, atol=1e-5)
    assert np.linalg.norm(expected[:2] - bare[:2]) > 0.005  # the payload matters


def test_conditioned_payloads_are_drawn_over_the_range():
    cond = OmniPrimitive(PrimitiveConfig(payload_max=5.0, payload_reach=0.12))
    p = np.asarray(jax.vmap(cond.draw_payload)(jax.random.split(jax.random.PRNGKey(1), 2048)))
    assert p[:, 0].min() >= 0 and p[:, 0].max() <= 5.0 and abs(p[:, 0].mean() - 2.5) < 0.15
    r = np.hypot(p[:, 1], p[:, 2])
    assert r.max() <= 0.12 + 1e-6 and abs(np.mean(r <= 0.12 / np.sqrt(2)) - 0.5) < 0.05  # uniform over the disc
    problem = cond.problem(jnp.int32(3), jax.random.PRNGKey(2))
    assert problem["payload"].shape == (3,)


def test_a_conditioned_policy_is_measured_over_the_payload_grid():
    """At 0 kg the conditioned env's table is the bare env's (same runs, same physics); the grid holds
    the nine payloads, and the heaviest changes what the same controller does."""
    from envs.omni import evaluation
    from mjxrl import primitives

    act = primitives.kinematic().act  # reads the first three observations only
    sizes = evaluation.Sizes(runs=2)
    env = OmniPrimitive(PrimitiveConfig(primitives="forward_1m,left_25cm", start_noise=0.02))
    cond = OmniPrimitive(PrimitiveConfig(primitives="forward_1m,left_25cm", start_noise=0.02, payload_max=5.0))
    bare = evaluation.table(env, act, 2, 0)
    result = evaluation.evaluate(cond, act, sizes, 0)
    grid = result["payload_grid"]
    assert len(grid) == 9 and "2.5 kg at (0.1, 0.05) m" in grid
    at_zero = grid["0 kg at (0, 0) m"]
    assert at_zero["dist_err_cm"] == pytest.approx(np.mean([r["dist_err_cm"] for r in bare.values()]), abs=1e-3)
    # the kinematic controller closes its loop within microns, but not the same ones with 5 kg aboard
    assert abs(grid["5 kg at (0.1, 0.05) m"]["dist_err_cm"] - at_zero["dist_err_cm"]) > 1e-4
    worst = min(g["worst_success_rate"] for g in grid.values())
    assert result["payload_grid_worst_success_rate"] == worst


def test_the_forecast_counts_the_envs_own_primitives_and_its_payload_grid():
    """The stages an evaluation forecasts come from the env's config: one primitive is 100 episodes, not
    eight primitives' 800; a conditioned env adds its payload grid (nine payloads up to 5 kg)."""
    from mjxrl import evaluation

    settings = evaluation.Settings()
    one = PrimitiveConfig(primitives="forward_1m")
    assert evaluation.stages(settings, "omni_primitive", one) == [("primitive episodes", 100)]
    cond = PrimitiveConfig(primitives="forward_1m,left_25cm", payload_max=5.0)
    assert evaluation.stages(settings, "omni_primitive", cond) == [
        ("primitive episodes", 200),
        ("payload grid episodes", 1800),
    ]
    assert "100 runs of each of 1 primitives" in evaluation.describe(settings, "omni_primitive", "x", one)


def test_the_excursion_is_the_largest_distance_from_the_start_goal_segment():
    """By hand: beside the segment, past its goal and behind its start; the largest of a run's poses."""
    from envs.omni.evaluation import excursion

    start, goal = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]])
    for pose, distance in (((0.5, 0.2), 0.2), ((1.3, 0.0), 0.3), ((-0.1, 0.1), np.hypot(0.1, 0.1))):
        poses = np.array([[[0.5, 0.0, 0.0], [*pose, 0.0], [1.0, 0.0, 0.0]]])
        assert excursion(poses, start, goal)[0] == pytest.approx(distance)


def test_a_move_that_swings_wide_is_measured_by_its_excursion():
    """The kinematic controller drives forward 1 m along the segment; one that first drives left for
    three seconds swings off it by as much as its trace's largest |y| (the trace read apart, by
    `navigation.make_executor`), though both may end on the goal."""
    from envs.omni import evaluation
    from mjxrl import navigation, primitives

    kin = primitives.kinematic().act
    left = jnp.asarray(omni.wheel_speeds(jnp.array([0.0, 0.2, 0.0])) / omni.MAX_WHEEL_SPEED)

    @jax.jit
    def swing(obs):  # the observation's last entry is the episode's fraction left
        return jnp.where(obs[:, -1:] > 0.75, left[None], kin(obs))

    env = OmniPrimitive(PrimitiveConfig(primitives="forward_1m"))
    straight = evaluation.table(env, kin, 2, 0)["forward_1m"]
    wide = evaluation.table(env, swing, 2, 0)["forward_1m"]
    assert straight["excursion_cm_max"] < 1.0
    _, poses = navigation.make_executor(env, swing)(
        jnp.zeros(1, jnp.int32), jnp.zeros((1, 3)), jnp.array([[1.0, 0.0, 0.0]])
    )
    by_hand = np.abs(np.asarray(poses)[0, :, 1]).max() * 100
    assert by_hand > 20.0 and wide["excursion_cm_max"] == pytest.approx(by_hand, rel=1e-3)
