"""Run an exported policy with NumPy alone (no jax): `NumpyPolicy(DIR/export)(obs) -> action`.

`python -m mjxrl.export run=DIR format=npz` writes `policy.npz` (the weights and every other
constant) and `program.json` (the policy's computation as a list of array operations, traced from
the JAX policy with the observation normaliser and the action bound in it). This module only reads
those two files (`allow_pickle=False`) and interprets the operations with NumPy.
"""

import json
from pathlib import Path

import numpy as np

# The elementwise operations a program may hold: name -> (its ONNX operator, or None where the
# exporter writes it as two, its NumPy function). The exporter traces and writes exactly these.
BINARY = {
    "add": ("Add", np.add),
    "sub": ("Sub", np.subtract),
    "mul": ("Mul", np.multiply),
    "div": ("Div", np.divide),
    "max": ("Max", np.maximum),
    "min": ("Min", np.minimum),
    "pow": ("Pow", np.power),
}
UNARY = {
    "neg": ("Neg", np.negative),
    "tanh": ("Tanh", np.tanh),
    "exp": ("Exp", np.exp),
    "log": ("Log", np.log),
    "sqrt": ("Sqrt", np.sqrt),
    "abs": ("Abs", np.abs),
    "rsqrt": (None, lambda x: 1.0 / np.sqrt(x)),
    "logistic": ("Sigmoid", lambda x: 1.0 / (1.0 + np.exp(-x))),
}


def run_op(op: dict, args: list[np.ndarray], batch: int) -> list[np.ndarray]:
    """One operation of a program on NumPy arrays; `batch` replaces the traced batch size in shapes."""
    name, p = op["op"], op.get("params", {})

    def shape(s):
        return tuple(batch if d == "B" else d for d in s)

    if name in BINARY:
        return [BINARY[name][1](args[0], args[1]).astype(np.float32)]
    if name in UNARY:
        return [UNARY[name][1](args[0]).astype(np.float32)]
    if name == "integer_pow":
        return [np.power(args[0], p["y"]).astype(np.float32)]
    if name == "matmul":
        return [(args[0] @ args[1]).astype(np.float32)]
    if name == "reshape":
        return [args[0].reshape(shape(p["shape"]))]
    if name == "broadcast_in_dim":
        x, out = args[0], shape(p["shape"])
        expanded = [1] * len(out)
        for i, d in enumerate(p["dims"]):
            expanded[d] = x.shape[i]
        return [np.broadcast_to(x.reshape(expanded), out).copy()]
    if name == "cast":
        return [args[0].astype(p["dtype"])]
    if name == "concatenate":
        return [np.concatenate(args, axis=p["axis"])]
    if name == "slice":
        return [args[0][tuple(slice(a, b) for a, b in zip(p["start"], p["limit"], strict=True))]]
    if name == "split":
        return np.split(args[0], np.cumsum(p["sizes"])[:-1], axis=p["axis"])
    if name == "squeeze":
        return [np.squeeze(args[0], axis=tuple(p["dims"]))]
    if name == "clamp":  # jax's argument order: (min, x, max)
        return [np.clip(args[1], args[0], args[2]).astype(np.float32)]
    raise ValueError(f"operation '{name}' is not one this runtime knows")


def run_program(program: dict, consts: dict, obs: np.ndarray) -> dict:
    obs = np.asarray(obs, np.float32)
    if obs.ndim != 2 or obs.shape[1] != program["obs_dim"]:
        raise ValueError(f"observations must be [B, {program['obs_dim']}], got {list(obs.shape)}")
    env = dict(consts)
    env[program["input"]] = obs
    for op in program["ops"]:
        outs = run_op(op, [env[a] for a in op["in"]], obs.shape[0])
        env.update(zip(op["out"], outs, strict=True))
    return {name: env[var] for name, var in program["outputs"].items()}


class NumpyPolicy:
    """`policy(obs [B, obs_dim]) -> action [B, act_dim]` from an export directory, NumPy only."""

    def __init__(self, directory: str | Path):
        directory = Path(directory)
        self.program = json.loads((directory / "program.json").read_text())
        with np.load(directory / "policy.npz", allow_pickle=False) as f:
            self.consts = {k: np.asarray(f[k]) for k in f.files}

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return run_program(self.program, self.consts, obs)["action"]

    def command(self, obs: np.ndarray) -> np.ndarray:
        """The action in the env's physical units (`metadata.json`'s `action_scale` times the action)."""
        return run_program(self.program, self.consts, obs)["command"]
