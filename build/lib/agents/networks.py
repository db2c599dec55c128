"""Networks shared by the agents: MLPs, a fused critic ensemble, the tanh-Gaussian policy head."""

from collections.abc import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

ACTIVATIONS: dict[str, Callable[[jax.Array], jax.Array]] = {
    "relu": nn.relu,
    "tanh": nn.tanh,
    "elu": nn.elu,
    "silu": nn.silu,
}

# `network=thesis`: stable-baselines3 as the thesis ran it, two hidden layers of 100 tanh units.
NETWORKS = {"default": ((256, 256), "relu"), "thesis": ((100, 100), "tanh")}


class MLP(nn.Module):
    """Fully connected layers `hidden` with `activation`, then a linear layer of `out` units."""

    hidden: Sequence[int]
    out: int
    activation: str = "relu"
    out_init: Callable = nn.initializers.lecun_normal()  # the last layer's kernel (flax's default)

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        act = ACTIVATIONS[self.activation]
        for width in self.hidden:
            x = act(nn.Dense(width)(x))
        return nn.Dense(self.out, kernel_init=self.out_init)(x)


class QEnsemble(nn.Module):
    """`num` independent Q(s, a) MLPs evaluated as one batched network: `[..., num]` values.

    The parameters of all members are stacked on a leading axis and the members run under `vmap`,
    so the twin critics of SAC/TD3 cost one set of (batched) matrix products instead of two.
    """

    hidden: Sequence[int]
    num: int = 2
    activation: str = "relu"

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        ensemble = nn.vmap(
            MLP,
            variable_axes={"params": 0},
            split_rngs={"params": True},
            in_axes=None,
            out_axes=-1,
            axis_size=self.num,
        )
        x = jnp.concatenate([obs, action], axis=-1)
        return ensemble(self.hidden, 1, self.activation)(x)[..., 0, :]


LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


def tanh_gaussian_sample(mean: jax.Array, log_std: jax.Array, key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Sample a = tanh(u), u ~ N(mean, exp(log_std)^2), and log pi(a): `[..., A]` -> `[..., A], [...]`.

    The change of variables follows Haarnoja et al. 2018 (SAC, appendix C), written in the
    numerically stable form log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)).
    """
    std = jnp.exp(log_std)
    noise = jax.random.normal(key, mean.shape, mean.dtype)
    u = mean + std * noise
    log_normal = -0.5 * noise**2 - log_std - 0.5 * jnp.log(2 * jnp.pi)
    log_det = 2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u))
    return jnp.tanh(u), jnp.sum(log_normal - log_det, axis=-1)


def split_policy_output(out: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Split a policy MLP's `[..., 2A]` output into mean and clipped log std, `[..., A]` each."""
    mean, log_std = jnp.split(out, 2, axis=-1)
    return mean, jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX)


class GaussianPolicy(nn.Module):
    """A Gaussian policy head for PPO: the MLP gives the mean, `log_std` is a free parameter per
    action dimension (state independent). Returns `(mean [..., A], log_std [A])`, or with
    `state_dependent_std` `(mean [..., A], log_std [..., A])`.

    `state_dependent_std`: log_std is `init_log_std` plus a second MLP of the observation whose last
    layer starts at zero (so every state starts at `init_log_std`), `[..., A]`. A goal-conditioned
    policy then keeps its noise where it still explores while it shrinks where it is precise; one
    shared vector shrinks for every goal at once."""

    hidden: Sequence[int]
    action_size: int
    activation: str = "tanh"
    init_log_std: float = -0.5
    state_dependent_std: bool = False

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        mean = MLP(self.hidden, self.action_size, self.activation)(obs)
        if self.state_dependent_std:
            noise = MLP(self.hidden, self.action_size, self.activation, nn.initializers.zeros, name="std")
            log_std = self.init_log_std + noise(obs)
        else:
            log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (self.action_size,))
        return mean, jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX)


def gaussian_log_prob(x: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """log N(x; mean, exp(log_std)^2) summed over the last axis: `[..., A]` -> `[...]`."""
    z = (x - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z**2 - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def gaussian_entropy(log_std: jax.Array) -> jax.Array:
    """Entropy of a diagonal Gaussian: sum_a (log_std_a + 0.5 log(2 pi e))."""
    return jnp.sum(log_std + 0.5 * jnp.log(2 * jnp.pi * jnp.e), axis=-1)
