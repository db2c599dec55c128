"""Obstacle scenes: YAML parsing, sampling, and the collision rule inside the reach env."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.panda import scene as scenes
from envs.panda.reach import SCENE_ENVS, PandaReach, ReachConfig, scene_config
from robots import collision, panda


def test_variable_parameters_sampled_in_range_and_observed_in_file_order(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(
        "floor: false\n"
        "obstacles:\n"
        "  - {type: sphere, center: [0.5, [0.1, 0.2], 0.3], radius: [0.05, 0.06]}\n"
        "  - {type: box, center: [[0.3, 0.4], 0, 0.5], size: [0.1, 0.2, 0.3]}\n"
    )
    scene = scenes.load(str(path))
    assert scene.variables == ("sphere0.center[1]", "sphere0.radius", "box0.center[0]")
    obstacles, v = jax.jit(jax.vmap(scene.sample))(jax.random.split(jax.random.PRNGKey(0), 500))
    v = np.asarray(v)
    np.testing.assert_array_equal(v[:, 0], np.asarray(obstacles.spheres)[:, 0, 1])
    np.testing.assert_array_equal(v[:, 1], np.asarray(obstacles.spheres)[:, 0, 3])
    np.testing.assert_array_equal(v[:, 2], np.asarray(obstacles.boxes)[:, 0, 0])
    assert v[:, 0].min() >= 0.1 and v[:, 0].max() <= 0.2 and v[:, 2].min() >= 0.3 and v[:, 2].max() <= 0.4
    np.testing.assert_allclose(np.asarray(obstacles.boxes)[0, 0, 3:], [0.05, 0.1, 0.15])  # half extents
    assert np.all(np.isneginf(np.asarray(obstacles.floor)))


@pytest.mark.parametrize(
    "text, message",
    [
        ("obstacles: [{type: cone, center: [0, 0, 0]}]", "needs type box, sphere or capsule"),
        ("obstacles: [{type: box, center: [0, 0], size: [1, 1, 1]}]", "center needs 3 numbers"),
        ("obstacles: [{type: box, center: [0, 0, 0], size: [1, 1, -1]}]", "size must be > 0"),
        ("obstacles: [{type: box, center: [0, [2, 1], 0], size: [1, 1, 1]}]", "low 2 is above high 1"),
        ("obstacles: [{type: sphere, center: [0, 0, 0], radius: 1, size: 2}]", "takes exactly center, radius"),
        ("colour: red", "unknown key 'colour'"),
        ("target: {low: [0, 0]}", "target needs low"),
    ],
)
def test_bad_scene_files_say_what_is_wrong(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message.replace("[", r"\[")):
        scenes.load(str(path))


def test_unknown_scene_name_lists_the_builtins():
    with pytest.raises(ValueError, match="cuboid, pole, poles, stick, wall"):
        ReachConfig(scene="spiral")


@pytest.fixture(scope="module")
def scene_resets():
    """256 resets of every built-in scene, drawn as the lanes of one padded program (one compilation for
    the five; a lane draws what its scene alone draws, which the padded-lanes test below checks): per
    scene, its own env and the draws' (clearance, target, observation)."""
    names = sorted(SCENE_ENVS)
    padded = PandaReach.padded([scene_config(n)() for n in names])
    shared = PandaReach(padded[0])

    def check(values, key):
        state = shared.with_values(values).reset(key)
        q, ob = state.pipeline_state.qpos, state.info["obstacles"]
        return collision.clearance(q, ob), state.info["target"], state.obs

    run = jax.jit(jax.vmap(check, in_axes=(None, 0)))
    keys = jax.random.split(jax.random.PRNGKey(3), 256)
    out = {}
    for name, cfg in zip(names, padded, strict=True):
        values = {f: jax.tree.map(jnp.asarray, shared.encode(f, getattr(cfg, f))) for f in PandaReach.traceable}
        out[name] = (PandaReach(scene_config(name)()), run(values, keys), shared.observation_size)
    return out


@pytest.mark.parametrize("env_name", sorted(SCENE_ENVS))
def test_scene_episodes_start_free_with_reachable_free_targets(env_name, scene_resets):
    env, (clear, targets, obs), padded_size = scene_resets[env_name]
    assert float(jnp.min(clear)) >= 0.0
    v = env.scene.num_variables
    assert obs.shape == (256, padded_size) and env.observation_size == 30 + v
    assert np.all(np.asarray(obs)[:, 30 + v :] == 0.0), "the padded slots beyond this scene's are zeros"
    if env.scene.target_low is not None:
        inside = np.all(
            (np.asarray(targets) >= env.scene.target_low) & (np.asarray(targets) <= env.scene.target_high), 1
        )
        assert inside.all()  # drawn again until a target lies inside (the wall: 1.4 % did not before)


def _blocked_env(tmp_path, **overrides) -> PandaReach:
    """A scene whose box sits far from the arm (satisfiable); `_blocked_start` moves it onto the gripper."""
    path = tmp_path / "blocked.yaml"
    path.write_text("obstacles: [{type: box, center: [3.0, 0.0, 0.3], size: [0.6, 0.6, 0.3]}]\n")
    return PandaReach(ReachConfig(scene=str(path), reset_actions=0, **overrides))


def _blocked_start(env: PandaReach):
    """An episode whose box encloses the gripper at home: every step of the arm collides. (Drawn
    configurations never start in collision, so the problem is made by hand.)"""
    g = panda.gripper_pose(jnp.asarray(panda.HOME, jnp.float32)).pos
    problem = env.sample_problem(jax.random.PRNGKey(0))
    obstacles = problem["obstacles"]
    boxes = obstacles.boxes.at[0, :3].set(g)
    problem = {**problem, "obstacles": obstacles._replace(boxes=boxes)}
    return env.reset_to(problem, jax.random.PRNGKey(1))


def test_an_unsatisfiable_scene_is_refused(tmp_path):
    g = np.asarray(panda.gripper_pose(jnp.asarray(panda.HOME, jnp.float32)).pos)
    path = tmp_path / "home_blocked.yaml"
    path.write_text(f"obstacles: [{{type: box, center: {g.round(3).tolist()}, size: [0.6, 0.6, 0.3]}}]\n")
    with pytest.raises(ValueError, match="unsatisfiable: none of 512 draws"):
        PandaReach(ReachConfig(scene=str(path))).check_satisfiable()
    region = tmp_path / "out_of_reach.yaml"  # a target region no gripper position reaches
    region.write_text("target: {low: [2.0, 2.0, 2.0], high: [2.1, 2.1, 2.1]}\n")
    with pytest.raises(ValueError, match="inside its target region"):
        PandaReach(ReachConfig(scene=str(region))).check_satisfiable()
    assert PandaReach(scene_config("panda_wall")()).check_satisfiable() > 0.5


def test_a_collision_adds_its_reward_and_ends_the_episode(tmp_path):
    env = _blocked_env(tmp_path, collision_reward=-1000.0, step_penalty=0.1)
    state = env.step(_blocked_start(env), jnp.zeros(7))
    assert float(state.reward) == pytest.approx(-1000.1)
    assert float(state.done) == 1.0 and float(state.info["truncation"]) == 0.0  # a termination
    assert float(state.metrics["collisions"]) == 1.0 and float(state.metrics["success"]) == 0.0


def test_collisions_are_counted_when_they_do_not_end_the_episode(tmp_path):
    env = _blocked_env(tmp_path, collision_ends=False, collision_reward=-5.0, step_penalty=0.0)
    state = _blocked_start(env)
    for _ in range(3):
        state = env.step(state, jnp.zeros(7))
    assert float(state.done) == 0.0
    assert float(state.metrics["collisions"]) == 3.0 and float(state.info["episode_return"]) == pytest.approx(-15.0)


def test_clearance_observation(tmp_path):
    env = _blocked_env(tmp_path, clearance_obs=True)
    state = _blocked_start(env)
    assert state.obs.shape == (30 + collision.NUM_FRAMES,)
    expected = np.minimum(np.asarray(collision.frame_clearances(state.pipeline_state.qpos, state.info["obstacles"])), 1)
    np.testing.assert_allclose(np.asarray(state.obs[30:]), expected, rtol=1e-6)
    assert expected[-1] < 0  # the hand is inside the box


def test_train_refuses_an_unsatisfiable_scene_in_one_line(tmp_path, capsys):
    from mjxrl import train

    g = np.asarray(panda.gripper_pose(jnp.asarray(panda.HOME, jnp.float32)).pos)
    path = tmp_path / "home_blocked.yaml"
    path.write_text(f"obstacles: [{{type: box, center: {g.round(3).tolist()}, size: [0.6, 0.6, 0.3]}}]\n")
    assert train.main(["env=panda", f"env.scene={path}", f"run_dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "env=panda: scene" in err[0] and "is unsatisfiable" in err[0], err
    assert not (tmp_path / "run").exists()


def test_scenes_are_lanes_of_one_padded_env_and_padding_changes_no_draw(optimized):
    """Four scene envs as the lanes of one program (`PandaReach.padded`, the scene, horizon and
    clearance traced): a lane steps as its padded config alone does, and a lane draws (obstacles,
    target, start) what its own unpadded env draws, to the bit. (Compiled at XLA's full optimisation,
    as the commands compile: at the suite's lowest level the two programs round differently, by one
    float32 step in a few observations.)"""
    names = ["panda", "panda_cuboid", "panda_poles", "panda_wall"]
    own = [scene_config(n)() if n != "panda" else ReachConfig() for n in names]
    own[1] = dataclasses.replace(own[1], clearance_obs=True)
    padded = PandaReach.padded(own)
    assert {(c.pad_boxes, c.pad_variables, c.pad_steps, c.pad_clearance) for c in padded} == {(2, 4, 100, True)}
    shared = PandaReach(padded[0])
    assert shared.episode_bound == 100 and shared.observation_size == 30 + 4 + 9
    key = jax.random.PRNGKey(3)
    actions = jax.random.uniform(jax.random.PRNGKey(4), (3, 7), minval=-1.0, maxval=1.0)

    def roll(env, values=None):
        lane = (lambda v: env.with_values(v)) if values is not None else (lambda v: env)
        reset, step = jax.jit(lambda v, k: lane(v).reset(k)), jax.jit(lambda v, s, a: lane(v).step(s, a))
        out = [reset(values, key)]
        for a in actions:
            out.append(step(values, out[-1], a))
        return out

    lanes = {}
    for name, cfg in zip(names, padded, strict=True):
        lanes[name] = roll(shared, {f: shared.encode(f, getattr(cfg, f)) for f in PandaReach.traceable})
    alone = roll(PandaReach(padded[3]))  # the wall's lane alone, with its padded config
    for a, b in zip(lanes["panda_wall"], alone, strict=True):
        np.testing.assert_allclose(np.asarray(a.obs), np.asarray(b.obs), rtol=1e-6, atol=1e-6)
        assert float(a.reward) == pytest.approx(float(b.reward), abs=1e-6) and float(a.done) == float(b.done)
    for name, cfg in list(zip(names, own, strict=True))[2:]:  # sampled obstacles; a target region
        env = PandaReach(cfg)
        first, v = lanes[name][0], env.scene.num_variables
        unpadded = jax.jit(env.reset)(key)
        np.testing.assert_array_equal(np.asarray(unpadded.obs)[: 30 + v], np.asarray(first.obs)[: 30 + v], name)
        assert np.all(np.asarray(first.obs)[30 + v : 34] == 0.0), "padding slots are zeros"
        real = collision.Obstacles.real(np.asarray(first.info["obstacles"].boxes))
        np.testing.assert_array_equal(real, np.asarray(unpadded.info["obstacles"].boxes), name)
    clear = np.asarray(lanes["panda_cuboid"][1].obs)[34:]
    assert np.all(clear > 0) and np.all(np.asarray(lanes["panda"][1].obs)[34:] == 0.0), "the switch reached the slot"
    assert [int(s.done) for s in lanes["panda"]] == [0, 0, 0, 0]


def test_clearance_cost_grows_from_the_margin_to_contact(tmp_path):
    """env.clearance_cost=k: -k x max(0, 1 - d / margin) on every step, d the arm's distance to the
    nearest obstacle (`obstacle_distances`, checked against MuJoCo in test_collision): nothing far
    from the box, the linear share inside the margin, k in contact (the collision's reward beside it)."""
    cost, margin = 2.0, 0.05
    env = _blocked_env(tmp_path, clearance_cost=cost, clearance_margin=margin, step_penalty=0.1, collision_reward=-10.0)
    plain = _blocked_env(tmp_path, step_penalty=0.1, collision_reward=-10.0)
    inside = _blocked_start(env)
    assert float(env.step(inside, jnp.zeros(7)).reward) == pytest.approx(-0.1 - 10.0 - cost)
    far = env.reset_to(env.sample_problem(jax.random.PRNGKey(0)), jax.random.PRNGKey(1))  # the box 3 m away
    assert float(env.step(far, jnp.zeros(7)).reward) == pytest.approx(float(plain.step(far, jnp.zeros(7)).reward))
    # the box slid along x off the gripper until the arm is 1-4 cm from it
    boxes = inside.info["obstacles"].boxes
    for shift in np.linspace(0.0, 0.6, 241):
        obstacles = inside.info["obstacles"]._replace(boxes=boxes.at[0, 0].add(shift))
        d = float(jnp.min(collision.obstacle_distances(inside.pipeline_state.qpos, obstacles)))
        if 0.01 < d < 0.04:
            break
    else:
        pytest.fail("no shift put the box 1-4 cm from the arm")
    near = inside.replace(info={**inside.info, "obstacles": obstacles})
    stepped = env.step(near, jnp.zeros(7))  # the zero command from rest: the arm stays where it is
    np.testing.assert_allclose(stepped.pipeline_state.qpos, inside.pipeline_state.qpos, atol=1e-5)
    d = float(jnp.min(collision.obstacle_distances(stepped.pipeline_state.qpos, obstacles)))
    assert float(stepped.metrics["collisions"]) == 0.0
    assert float(stepped.reward) == pytest.approx(-0.1 - cost * (1.0 - d / margin), abs=1e-4)
    with pytest.raises(ValueError, match="env.clearance_margin must be > 0"):
        ReachConfig(clearance_margin=0.0)
