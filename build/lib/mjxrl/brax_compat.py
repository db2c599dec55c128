"""Running brax's own trainers on this jax: `jax.device_put_replicated` (which brax 0.14's trainers
call) was removed from jax; for one device it is a stack of one copy, put on that device."""

import jax
import jax.numpy as jnp


def device_put_replicated(x, devices):
    if len(devices) != 1:
        raise NotImplementedError("the device_put_replicated shim covers one device; brax's pmap needs more")
    return jax.device_put(jax.tree.map(lambda a: jnp.expand_dims(jnp.asarray(a), 0), x), devices[0])


def install() -> None:
    """Give jax the function brax's trainers expect, where jax lacks it."""
    if not hasattr(jax, "device_put_replicated"):
        jax.device_put_replicated = device_put_replicated
