"""SAC's targets and losses, the tanh-Gaussian head, replay and normaliser, against hand values."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from agents import networks, normalizer, off_policy, replay, sac


def test_soft_q_target_by_hand():
    y = sac.soft_q_target(
        r_t=jnp.array([1.0, -0.1]),
        terminal_t=jnp.array([0.0, 1.0]),
        discount=0.9,
        q_tp1_min=jnp.array([2.0, 3.0]),
        log_pi_tp1=jnp.array([-1.0, 0.5]),
        alpha=jnp.asarray(0.2),
    )
    # 1 + 0.9 (2 - 0.2 * -1) = 2.98; a terminal transition keeps its reward only
    np.testing.assert_allclose(y, [2.98, -0.1], rtol=1e-6)


def test_critic_actor_and_temperature_losses_by_hand():
    q = jnp.array([[1.0, 2.0], [3.0, 5.0]])
    # errors [[-1, 0], [-1, 1]]: member means 1 and 0.5, halved sum 0.75
    assert 0.5 * float(off_policy.critic_loss(q, jnp.array([2.0, 4.0]))) == pytest.approx(0.75)
    # mean(0.5 * -1 - 1, 0.5 * 2 - 3) = mean(-1.5, -2)
    assert float(sac.actor_loss_value(q, jnp.array([-1.0, 2.0]), jnp.asarray(0.5))) == pytest.approx(-1.75)
    log_alpha = jnp.log(0.5)
    log_pi = jnp.array([-1.0, 2.0])
    loss, grad = jax.value_and_grad(sac.alpha_loss_value)(log_alpha, log_pi, -1.0)
    # -log(0.5) * mean(-2, 1) and d/dlog_alpha = -mean(log_pi + target) = 0.5
    assert float(loss) == pytest.approx(0.5 * np.log(0.5), rel=1e-6)
    assert float(grad) == pytest.approx(0.5)


def test_tanh_gaussian_log_prob_matches_numpy():
    mean = jnp.array([[0.3, -0.5, 1.2], [0.0, 0.8, -2.0]])
    log_std = jnp.array([[-0.5, 0.1, -1.0], [0.3, -2.0, 0.0]])
    action, log_pi = networks.tanh_gaussian_sample(mean, log_std, jax.random.PRNGKey(0))
    a = np.asarray(action, np.float64)
    u = np.arctanh(a)
    std = np.exp(np.asarray(log_std, np.float64))
    normal = -0.5 * ((u - np.asarray(mean)) / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)
    expected = np.sum(normal - np.log(1 - a**2), axis=-1)
    np.testing.assert_allclose(log_pi, expected, rtol=1e-4, atol=1e-4)
    assert (np.abs(a) < 1).all()


def test_policy_head_clips_log_std():
    mean, log_std = networks.split_policy_output(jnp.array([[0.1, 0.2, 9.0, -9.0]]))
    np.testing.assert_allclose(mean, [[0.1, 0.2]])
    np.testing.assert_allclose(log_std, [[networks.LOG_STD_MAX, networks.LOG_STD_MIN]])


def test_q_ensemble_members_are_independent():
    critic = networks.QEnsemble((16, 16), 2)
    params = critic.init(jax.random.PRNGKey(0), jnp.zeros((1, 5)), jnp.zeros((1, 2)))
    q = critic.apply(params, jnp.ones((4, 5)), jnp.ones((4, 2)))
    assert q.shape == (4, 2)
    assert not np.allclose(q[:, 0], q[:, 1]), "members are initialised differently"
    # member j equals a plain MLP with member j's parameters
    single = networks.MLP((16, 16), 1)
    member = jax.tree.map(lambda p: p[1], params["params"]["VmapMLP_0"])
    one = single.apply({"params": member}, jnp.ones((4, 7)))
    np.testing.assert_allclose(one[:, 0], q[:, 1], rtol=1e-5)


def test_polyak_target_update():
    old, new = {"w": jnp.array([1.0, 2.0])}, {"w": jnp.array([3.0, 6.0])}
    out = optax.incremental_update(new, old, 0.25)
    np.testing.assert_allclose(out["w"], [1.5, 3.0])  # (1 - tau) old + tau new


def test_ring_buffer_wraps_without_shifting():
    example = {"x": jnp.zeros(2)}
    buf = replay.init(example, capacity=8)
    batches = [{"x": jnp.full((4, 2), float(i))} for i in (1, 2, 3)]
    buf = replay.add(buf, batches[0])
    assert int(buf.size) == 4 and int(buf.index) == 4
    drawn = replay.sample(buf, jax.random.PRNGKey(0), 64)["x"]
    np.testing.assert_array_equal(np.unique(drawn), [1.0])  # only filled rows are drawn
    buf = replay.add(replay.add(buf, batches[1]), batches[2])
    assert int(buf.size) == 8 and int(buf.index) == 4
    np.testing.assert_array_equal(buf.data["x"][:, 0], [3, 3, 3, 3, 2, 2, 2, 2])
    with pytest.raises(ValueError, match="not a multiple"):
        replay.add(buf, {"x": jnp.zeros((3, 2))})


def test_running_normaliser_matches_numpy():
    rng = np.random.default_rng(0)
    data = rng.normal([1.0, -3.0, 10.0], [0.5, 2.0, 4.0], size=(300, 3))
    stats = normalizer.init(3)
    for chunk in np.split(data, [7, 50, 51, 200]):
        stats = normalizer.update(stats, jnp.asarray(chunk, jnp.float32))
    np.testing.assert_allclose(stats.mean, data.mean(0), rtol=1e-4)
    np.testing.assert_allclose(stats.var, data.var(0), rtol=1e-3)
    assert float(stats.count) == 300
    z = normalizer.normalize(stats, jnp.asarray(data, jnp.float32))
    np.testing.assert_allclose(np.asarray(z).mean(0), 0, atol=1e-3)
    np.testing.assert_allclose(np.asarray(z).std(0), 1, atol=1e-3)
