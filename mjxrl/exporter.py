"""A trained policy as array operations: traced from the JAX policy (its observation normaliser and
action bound included; constant parts folded), written as ONNX (`policy.onnx`, run with onnxruntime)
or as `policy.npz` + `program.json` (run by `mjxrl.numpy_policy` with NumPy alone), each checked
against JAX on random observations (it fails above 1e-4). The library of `python -m mjxrl.export`.
"""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper

from mjxrl import runs
from mjxrl.errors import UsageError
from mjxrl.numpy_policy import BINARY, UNARY, NumpyPolicy, run_op

TRACE_BATCH = 7  # the batch size traced; shapes holding it become the symbolic batch "B"
CALLS = ("jit", "pjit", "closed_call", "core_call", "custom_jvp_call", "custom_vjp_call", "remat", "checkpoint")


class ExportError(UsageError):
    """A policy that cannot be exported; the message is one line."""


class _Tracer:
    """The program being written from a jaxpr: its constants, the values that depend on the input,
    its ops; an op whose inputs are all constants is folded into a constant."""

    def __init__(self):
        self.consts: dict[str, np.ndarray] = {}
        self.dynamic: set[str] = {"obs"}
        self.ops: list[dict] = []
        self.counter = 0

    def fresh(self, prefix: str = "v") -> str:
        self.counter += 1
        return f"{prefix}{self.counter}"

    def const(self, value) -> str:
        name = self.fresh("c")
        self.consts[name] = np.asarray(value)
        return name

    def emit(self, op: str, ins: list[str], n_out: int = 1, params: dict | None = None) -> list[str]:
        outs = [self.fresh() for _ in range(n_out)]
        entry = {"op": op, "in": ins, "out": outs, "params": params or {}}
        if any(i in self.dynamic for i in ins):
            self.ops.append(entry)
            self.dynamic.update(outs)
        else:  # fold: every input is a constant
            values = run_op(entry, [self.consts[i] for i in ins], TRACE_BATCH)
            for name, value in zip(outs, values, strict=True):
                self.consts[name] = np.asarray(value)
        return outs

    def batch_shape(self, shape, ins: list[str]) -> list:
        """`shape` with the traced batch as "B" where the value depends on the input."""
        dyn = any(i in self.dynamic for i in ins)
        return ["B" if (dyn and i == 0 and d == TRACE_BATCH) else int(d) for i, d in enumerate(shape)]

    def walk(self, jaxpr, env: dict) -> list[str]:
        def read(v):
            return self.const(v.val) if hasattr(v, "val") else env[v]  # a literal, or a named value

        for eqn in jaxpr.eqns:
            name = eqn.primitive.name
            ins = [read(v) for v in eqn.invars]
            if name in CALLS:
                sub = eqn.params.get("jaxpr") or eqn.params.get("call_jaxpr") or eqn.params.get("fun_jaxpr")
                inner = sub.jaxpr if hasattr(sub, "consts") else sub
                sub_env = {v: self.const(c) for v, c in zip(inner.constvars, getattr(sub, "consts", []), strict=True)}
                sub_env.update(zip(inner.invars, ins, strict=True))
                outs = self.walk(inner, sub_env)
            elif name in BINARY or name in UNARY:
                outs = self.emit(name, ins)
            elif name in TRANSLATE:
                outs = TRANSLATE[name](self, eqn, eqn.params, ins)
            else:
                raise ExportError(f"the policy uses '{name}', which the exporter does not translate")
            for v, o in zip(eqn.outvars, outs, strict=True):
                env[v] = o
        return [read(v) for v in jaxpr.outvars]


def _matmul(t: _Tracer, eqn, p: dict, ins: list[str]) -> list[str]:
    (lc, rc), (lb, rb) = p["dimension_numbers"]
    shapes = [v.aval.shape for v in eqn.invars]
    if lb or rb or len(shapes[0]) != 2 or len(shapes[1]) != 2 or tuple(lc) != (1,) or tuple(rc) != (0,):
        raise ExportError(f"dot_general {p['dimension_numbers']} on {shapes} is not a matrix product")
    return t.emit("matmul", ins)


def _slice(t: _Tracer, eqn, p: dict, ins: list[str]) -> list[str]:
    if p.get("strides") not in (None, (1,) * len(p["start_indices"])):
        raise ExportError("strided slices are not supported")
    bounds = {"start": list(map(int, p["start_indices"])), "limit": list(map(int, p["limit_indices"]))}
    return t.emit("slice", ins, 1, bounds)


# jaxpr primitive -> the program's op (those of BINARY and UNARY map to themselves): the tracer's half of
# the op table, whose other halves are `numpy_policy.run_op` and `to_onnx`
TRANSLATE = {
    "integer_pow": lambda t, e, p, ins: t.emit("integer_pow", ins, 1, {"y": int(p["y"])}),
    "dot_general": _matmul,
    "reshape": lambda t, e, p, ins: t.emit("reshape", ins, 1, {"shape": t.batch_shape(p["new_sizes"], ins)}),
    "broadcast_in_dim": lambda t, e, p, ins: t.emit(
        "broadcast_in_dim",
        ins[:1],
        1,
        {"shape": t.batch_shape(p["shape"], ins), "dims": [int(d) for d in p["broadcast_dimensions"]]},
    ),
    "convert_element_type": lambda t, e, p, ins: t.emit("cast", ins, 1, {"dtype": np.dtype(p["new_dtype"]).name}),
    "copy": lambda t, e, p, ins: ins,
    "copy_p": lambda t, e, p, ins: ins,
    "optimization_barrier": lambda t, e, p, ins: ins,
    "concatenate": lambda t, e, p, ins: t.emit("concatenate", ins, 1, {"axis": int(p["dimension"])}),
    "slice": _slice,
    "split": lambda t, e, p, ins: t.emit(
        "split", ins, len(e.outvars), {"sizes": list(map(int, p["sizes"])), "axis": int(p["axis"])}
    ),
    "squeeze": lambda t, e, p, ins: t.emit("squeeze", ins, 1, {"dims": list(map(int, p["dimensions"]))}),
    "clamp": lambda t, e, p, ins: t.emit("clamp", ins),
}


def trace(fn, obs_dim: int) -> tuple[dict, dict]:
    """(program, constants) of `fn(obs [B, obs_dim]) -> action [B, A]`."""
    closed = jax.make_jaxpr(fn)(jnp.zeros((TRACE_BATCH, obs_dim), jnp.float32))
    t = _Tracer()
    jaxpr = closed.jaxpr
    env = {v: t.const(c) for v, c in zip(jaxpr.constvars, closed.consts, strict=True)}
    env[jaxpr.invars[0]] = "obs"
    (out,) = t.walk(jaxpr, env)
    if out not in t.dynamic:
        raise ExportError("the policy's action does not depend on the observation")
    program = {"input": "obs", "obs_dim": obs_dim, "ops": t.ops, "outputs": {"action": out}}
    return program, t.consts


def add_command(program: dict, consts: dict, scale: np.ndarray) -> None:
    name = "action_scale"
    consts[name] = np.asarray(scale, np.float32)[None, :]
    program["ops"].append(
        {"op": "mul", "in": [program["outputs"]["action"], name], "out": ["command_value"], "params": {}}
    )
    program["outputs"]["command"] = "command_value"


def prune(program: dict, consts: dict) -> dict:
    used = {i for op in program["ops"] for i in op["in"]} | set(program["outputs"].values())
    return {k: np.asarray(v, np.float32) if v.dtype.kind == "f" else v for k, v in consts.items() if k in used}


def to_onnx(program: dict, consts: dict, act_dim: int):
    nodes, inits = [], [numpy_helper.from_array(v, k) for k, v in consts.items()]
    extra = [0]

    def cst(value, dtype=np.int64):
        extra[0] += 1
        name = f"k{extra[0]}"
        inits.append(numpy_helper.from_array(np.asarray(value, dtype), name))
        return name

    simple = {k: onnx_op for k, (onnx_op, _) in (BINARY | UNARY).items() if onnx_op} | {"matmul": "MatMul"}
    for op in program["ops"]:
        kind, ins, outs, p = op["op"], op["in"], op["out"], op["params"]
        if kind in simple:
            nodes.append(helper.make_node(simple[kind], ins, outs))
        elif kind == "rsqrt":
            mid = outs[0] + "_sqrt"
            nodes += [helper.make_node("Sqrt", ins, [mid]), helper.make_node("Reciprocal", [mid], outs)]
        elif kind == "integer_pow":
            nodes.append(helper.make_node("Pow", [ins[0], cst(float(p["y"]), np.float32)], outs))
        elif kind == "reshape":
            nodes.append(helper.make_node("Reshape", [ins[0], cst([-1 if d == "B" else d for d in p["shape"]])], outs))
        elif kind == "broadcast_in_dim":
            expanded = [1] * len(p["shape"])
            for d in p["dims"]:
                expanded[d] = p["shape"][d]
            if expanded != p["shape"]:
                raise ExportError("a broadcast of a batch-dependent value is not supported in ONNX export")
            nodes.append(helper.make_node("Reshape", [ins[0], cst([-1 if d == "B" else d for d in expanded])], outs))
        elif kind == "cast":
            if p["dtype"] != "float32":
                raise ExportError(f"a cast to {p['dtype']} is not supported in ONNX export")
            nodes.append(helper.make_node("Identity", ins, outs))
        elif kind == "concatenate":
            nodes.append(helper.make_node("Concat", ins, outs, axis=p["axis"]))
        elif kind == "slice":
            axes = list(range(len(p["start"])))
            nodes.append(helper.make_node("Slice", [ins[0], cst(p["start"]), cst(p["limit"]), cst(axes)], outs))
        elif kind == "split":
            nodes.append(helper.make_node("Split", [ins[0], cst(p["sizes"])], outs, axis=p["axis"]))
        elif kind == "squeeze":
            nodes.append(helper.make_node("Squeeze", [ins[0], cst(p["dims"])], outs))
        elif kind == "clamp":
            mid = outs[0] + "_lo"
            nodes += [helper.make_node("Max", [ins[1], ins[0]], [mid]), helper.make_node("Min", [mid, ins[2]], outs)]
        else:
            raise ExportError(f"operation '{kind}' has no ONNX translation")
    renames = []
    for name, var in program["outputs"].items():
        renames.append(helper.make_node("Identity", [var], [name]))
    graph = helper.make_graph(
        nodes + renames,
        "mjxrl_policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", program["obs_dim"]])],
        [helper.make_tensor_value_info(n, TensorProto.FLOAT, ["batch", act_dim]) for n in program["outputs"]],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="mjxrl")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def _observation_layout(env) -> str:
    doc = type(env).__doc__ or ""
    parts = [p.strip() for p in doc.split("\n\n") if p.strip().startswith("Observation")]
    return " ".join(parts[0].split()) if parts else ""


def write(fn, env, fmt: str, out: Path) -> tuple[list[str], float, np.ndarray]:
    """Export `fn(obs) -> action` of `env` into `out` as `fmt`; (files, max difference from JAX, action scale)."""
    program, consts = trace(fn, env.observation_size)
    scale = np.asarray(env.action_scale, np.float32)
    add_command(program, consts, scale)
    consts = prune(program, consts)
    rng = np.random.default_rng(0)
    obs = (rng.standard_normal((64, env.observation_size)) * 2.0).astype(np.float32)
    reference = np.asarray(jax.jit(fn)(jnp.asarray(obs)))
    out.mkdir(parents=True, exist_ok=True)
    if fmt == "npz":
        np.savez(out / "policy.npz", **consts)
        (out / "program.json").write_text(json.dumps(program, indent=1) + "\n")
        exported = NumpyPolicy(out)(obs)
        files = ["policy.npz", "program.json"]
    else:
        model = to_onnx(program, consts, env.action_size)
        (out / "policy.onnx").write_bytes(model.SerializeToString())
        session = ort.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
        exported = session.run(["action"], {"obs": obs})[0]
        files = ["policy.onnx"]
    error = float(np.max(np.abs(exported - reference)))
    if not error <= 1e-4:
        raise ExportError(f"the exported policy differs from the JAX policy by {error:.2e} (> 1e-4)")
    return files, error, scale


def export(run_dir: Path, fmt: str, seed_index: int = 0) -> dict:
    """Export the run's policy as `fmt` into DIR/export/; returns `metadata.json`'s entry of this format.

    `metadata.json` keeps one entry per exported format (exporting ONNX after npz keeps npz's)."""
    if fmt not in ("onnx", "npz"):
        raise UsageError(f"format must be onnx or npz, got {fmt!r}")
    run = runs.load(Path(run_dir), seed_index)
    env, cfg = run.env, run.cfg

    def fn(obs):
        return run.learner.policy(run.state, obs)

    out = runs.RunDir(run_dir).export
    files, error, scale = write(fn, env, fmt, out)
    meta_path = out / "metadata.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    meta.update(
        {
            "env": cfg.env_name,
            "env_config": cfg.to_dict()["env"],
            "algo": cfg.algo_name,
            "inputs": {"obs": {"dtype": "float32", "shape": ["batch", env.observation_size]}},
            "outputs": {
                "action": {"dtype": "float32", "shape": ["batch", env.action_size], "range": [-1.0, 1.0]},
                "command": {"dtype": "float32", "shape": ["batch", env.action_size], "is": "action x action_scale"},
            },
            "action_scale": scale.tolist(),
            "observation_layout": _observation_layout(env),
            "config": cfg.to_dict(),
        }
    )
    entry = {"files": files, "env_steps": run.env_steps, "seed_index": seed_index, "max_abs_difference_vs_jax": error}
    meta.setdefault("formats", {})[fmt] = entry
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    return {**meta, **entry, "format": fmt}
