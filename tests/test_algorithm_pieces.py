"""PPO's GAE and losses, TD3/DDPG's targets, against NumPy loops and hand-computed values."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents import off_policy, ppo, td3


def _numpy_gae(r, v, v_next, terminal, done, discount, lam):
    """The textbook backward loop, one environment at a time."""
    steps, envs = r.shape
    adv = np.zeros_like(r)
    for b in range(envs):
        running = 0.0
        for t in reversed(range(steps)):
            delta = r[t, b] + discount * (1 - terminal[t, b]) * v_next[t, b] - v[t, b]
            running = delta + discount * lam * (1 - done[t, b]) * running
            adv[t, b] = running
    return adv, adv + v


def test_gae_matches_a_numpy_loop_with_truncations_and_terminations():
    rng = np.random.default_rng(0)
    steps, envs = 12, 5
    r, v, v_next = (rng.normal(size=(steps, envs)) for _ in range(3))
    done = (rng.random((steps, envs)) < 0.25).astype(np.float64)
    terminal = done * (rng.random((steps, envs)) < 0.5)  # half the episode ends are truncations
    assert (done - terminal).sum() > 0 and terminal.sum() > 0
    adv, ret = ppo.gae(*(jnp.asarray(x, jnp.float32) for x in (r, v, v_next, terminal, done)), 0.97, 0.9)
    adv_np, ret_np = _numpy_gae(r, v, v_next, terminal, done, 0.97, 0.9)
    np.testing.assert_allclose(adv, adv_np, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(ret, ret_np, rtol=1e-5, atol=1e-5)


def test_gae_by_hand():
    # one env, three steps: truncated at t=1 (bootstraps V(s'_1) = 5, cuts the trace), then running
    r = jnp.array([[1.0], [2.0], [3.0]])
    v = jnp.array([[0.5], [1.0], [2.0]])
    v_next = jnp.array([[1.0], [5.0], [4.0]])
    terminal = jnp.zeros((3, 1))
    done = jnp.array([[0.0], [1.0], [0.0]])
    adv, _ = ppo.gae(r, v, v_next, terminal, done, 0.5, 0.5)
    a2 = 3 + 0.5 * 4 - 2  # 3
    a1 = 2 + 0.5 * 5 - 1  # 3.5, nothing from t=2 crosses the boundary
    a0 = (1 + 0.5 * 1 - 0.5) + 0.25 * a1  # 1.875
    np.testing.assert_allclose(adv[:, 0], [a0, a1, a2], rtol=1e-6)
    adv_t, _ = ppo.gae(r, v, v_next, done, done, 0.5, 0.5)  # the same end as a termination
    assert float(adv_t[1, 0]) == pytest.approx(2 - 1)


def test_clipped_surrogate_by_hand():
    log_pi_old = jnp.zeros(4)
    log_pi = jnp.log(jnp.array([1.5, 0.5, 1.1, 0.9]))
    advantage = jnp.array([1.0, 1.0, -2.0, -2.0])
    loss, clip_fraction = ppo.clipped_surrogate_loss(log_pi, log_pi_old, advantage, 0.2)
    # min(1.5, 1.2) = 1.2; min(0.5, 0.8) = 0.5; min(-2.2, -2.2) = -2.2; min(-1.8, -1.8) = -1.8
    assert float(loss) == pytest.approx(-(1.2 + 0.5 - 2.2 - 1.8) / 4, rel=1e-6)
    assert float(clip_fraction) == pytest.approx(0.5)


def test_value_loss_clipped_and_plain_by_hand():
    v, v_old, target = jnp.array([2.0, 0.0]), jnp.array([1.0, 0.5]), jnp.array([3.0, 1.0])
    assert float(ppo.value_loss(v, v_old, target, None)) == pytest.approx(0.5 * (1 + 1) / 2)
    # clipped values 1.2 and 0.3: errors (1.8^2 = 3.24 > 1) and (0.7^2 = 0.49 < 1)
    assert float(ppo.value_loss(v, v_old, target, 0.2)) == pytest.approx(0.5 * (3.24 + 1.0) / 2, rel=1e-6)


def test_td3_target_and_smoothing_by_hand():
    a = td3.smoothed_target_action(jnp.array([0.9, -0.2, 0.0]), jnp.array([0.8, -0.1, -0.7]), 0.5)
    np.testing.assert_allclose(a, [1.0, -0.3, -0.5], rtol=1e-6)  # noise clipped to 0.5, action to 1
    y = td3.td3_target(jnp.array([1.0, 2.0]), jnp.array([0.0, 1.0]), 0.9, jnp.array([[3.0, 2.0], [7.0, 8.0]]))
    np.testing.assert_allclose(y, [1 + 0.9 * 2.0, 2.0], rtol=1e-6)
    q = jnp.array([[1.0, 2.0], [3.0, 5.0]])
    assert float(off_policy.critic_loss(q, jnp.array([2.0, 4.0]))) == pytest.approx(1.0 + 0.5)
    assert float(td3.actor_loss_value(jnp.array([1.0, 3.0]))) == pytest.approx(-2.0)


def test_ddpg_is_td3_configured():
    ddpg, ours = td3.DDPGConfig(), td3.TD3Config()
    assert (ddpg.num_critics, ddpg.policy_delay, ddpg.policy_noise) == (1, 1, 0.0)
    assert (ours.num_critics, ours.policy_delay) == (2, 2)
    same = {f.name for f in dataclasses.fields(ours)} - {"num_critics", "policy_delay", "policy_noise", "noise_clip"}
    assert all(getattr(ddpg, k) == getattr(ours, k) for k in same)


def test_compact_auto_reset_gives_every_finished_env_its_own_fresh_state():
    """For large batches only B/8 fresh states are drawn, unless more episodes finished at once."""
    from agents import rollout
    from envs.panda.reach import PandaReach, ReachConfig

    env = PandaReach(ReachConfig())
    batch = 128
    state = rollout.reset(env, jax.random.PRNGKey(0), batch)
    step = jax.jit(lambda s, k: rollout.auto_reset(env, s, k))
    for done in (jnp.arange(batch) % 9 == 0, jnp.ones(batch, bool)):  # 15 <= 16 slots; then all 128
        out = step(state.replace(done=done.astype(jnp.float32)), jax.random.PRNGKey(1))
        changed = np.any(np.asarray(out.info["target"] != state.info["target"]), axis=1)
        np.testing.assert_array_equal(changed, np.asarray(done))
        fresh = np.asarray(out.info["target"])[np.asarray(done)]
        assert len(np.unique(fresh.round(6), axis=0)) == len(fresh)  # no two share a fresh state
    assert rollout.reset_slots(batch) == 16 and rollout.reset_slots(32) == 32

    traced = []  # the reset is traced once into the program (it is its largest piece after the physics)

    class Counting(PandaReach):
        def reset(self, rng):
            traced.append(1)
            return super().reset(rng)

    jax.make_jaxpr(lambda s, k: rollout.auto_reset(Counting(ReachConfig()), s, k))(state, jax.random.PRNGKey(1))
    assert len(traced) == 1


def test_kl_estimate_matches_the_gaussians_closed_form():
    rng = np.random.default_rng(0)
    mu_old, s_old, mu, s = 0.3, 0.5, 0.45, 0.4
    x = rng.normal(mu_old, s_old, 400_000)  # samples of the rollout's policy

    def log_n(x, m, sd):
        return -0.5 * ((x - m) / sd) ** 2 - np.log(sd) - 0.5 * np.log(2 * np.pi)

    exact = np.log(s / s_old) + (s_old**2 + (mu_old - mu) ** 2) / (2 * s**2) - 0.5  # KL(old || new)
    kl = ppo.kl_estimate(jnp.asarray(log_n(x, mu, s)), jnp.asarray(log_n(x, mu_old, s_old)))
    assert float(kl) == pytest.approx(exact, rel=0.02)
    assert float(ppo.kl_estimate(jnp.zeros(3), jnp.zeros(3))) == 0.0


def test_the_learning_rate_adapts_by_hand():
    lr = jnp.float32(1e-3)
    assert float(ppo.adapt_learning_rate(lr, jnp.float32(0.05), 0.01)) == pytest.approx(1e-3 / 1.5)  # above 2x
    assert float(ppo.adapt_learning_rate(lr, jnp.float32(0.004), 0.01)) == pytest.approx(1.5e-3)  # below half
    assert float(ppo.adapt_learning_rate(lr, jnp.float32(0.015), 0.01)) == pytest.approx(1e-3)  # within
    assert float(ppo.adapt_learning_rate(jnp.float32(1e-5), jnp.float32(1.0), 0.01)) == pytest.approx(1e-5)  # floor
    with pytest.raises(ValueError, match="desired_kl"):
        ppo.PPOConfig(desired_kl=-0.1)


def test_ppo_adapts_its_learning_rate_once_a_minibatch():
    """With a desired KL far below any step's, every minibatch divides the rate by 1.5, except the
    iteration's first, whose parameters are the rollout's (KL 0: multiplied by 1.5)."""
    from envs.brax_env import BraxConfig, BraxEnv

    env = BraxEnv(BraxConfig(env_name="inverted_pendulum", episode_length=50))
    cfg = ppo.PPOConfig(total_steps=64, num_envs=8, unroll_length=8, num_minibatches=2, update_epochs=2, num_chunks=1)
    learner = ppo.make(dataclasses.replace(cfg, desired_kl=1e-9), env)
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    state, metrics = jax.jit(learner.train, static_argnums=1)(state, 1)
    lr = float(state.opt_state[1].hyperparams["learning_rate"])
    assert lr == pytest.approx(cfg.learning_rate * 1.5 / 1.5**3, rel=1e-5)
    assert float(metrics["kl"]) > 0


def test_state_dependent_std_starts_at_its_init_and_learns_per_state():
    """Every state starts at init_log_std; fitted to a target that depends on the observation, the
    noise comes to differ between states (one shared vector could not), the mean network untouched."""
    import optax

    from agents import networks

    obs = jax.random.normal(jax.random.PRNGKey(0), (64, 5))
    target = jnp.where(obs[:, :1] > 0, -2.0, 0.0) * jnp.ones((1, 3))  # quieter where obs[0] > 0
    policy = networks.GaussianPolicy((16,), 3, "relu", init_log_std=-0.5, state_dependent_std=True)
    params = policy.init(jax.random.PRNGKey(1), obs)
    mean0, log_std = policy.apply(params, obs)
    np.testing.assert_allclose(log_std, -0.5 * np.ones((64, 3)))

    def loss(p):
        return jnp.mean((policy.apply(p, obs)[1] - target) ** 2)

    opt = optax.adam(1e-2)
    state = opt.init(params)
    for _ in range(300):
        grads = jax.grad(loss)(params)
        updates, state = opt.update(grads, state)
        params = optax.apply_updates(params, updates)
    mean, log_std = policy.apply(params, obs)
    assert float(loss(params)) < 0.05
    quiet, loud = np.asarray(log_std)[np.asarray(obs[:, 0] > 0)], np.asarray(log_std)[np.asarray(obs[:, 0] <= 0)]
    assert quiet.mean() < -1.5 and loud.mean() > -0.5
    np.testing.assert_allclose(mean, mean0)  # the noise has its own network

    shared = networks.GaussianPolicy((16,), 3, "relu", init_log_std=-0.5)
    assert policy.apply(params, obs)[1].shape == (64, 3)
    assert shared.apply(shared.init(jax.random.PRNGKey(1), obs), obs)[1].shape == (3,)


def test_bound_loss_is_zero_inside_and_pulls_a_saturated_mean_back():
    """By hand: means (0.5, -1.1, 1.6) and (2.1, 0, -3.1) beyond 1.1 by (0, 0, 0.5) and (1.0, 0, 2.0):
    mean over the two samples of 0.25 and 5.0 = 2.625. Its gradient points each mean past the bound
    back toward it (2 (|m| - b) sign(m) / n) and is zero inside."""
    mean = jnp.asarray([[0.5, -1.1, 1.6], [2.1, 0.0, -3.1]])
    assert float(ppo.bound_loss(mean, 1.1)) == pytest.approx(2.625, rel=1e-6)
    grad = np.asarray(jax.grad(ppo.bound_loss)(mean, 1.1))
    np.testing.assert_allclose(grad, [[0.0, 0.0, 0.5], [1.0, 0.0, -2.0]], rtol=1e-6)
    assert float(ppo.bound_loss(mean * 0.5, 2.0)) == 0.0
    with pytest.raises(ValueError, match="bound_coef"):
        ppo.PPOConfig(bound_coef=-1.0)
