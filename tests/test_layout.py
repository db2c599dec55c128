"""The floors: robots at the bottom; envs, agents and planners beside each other on it; mjxrl on top.
No module imports a higher floor or a neighbour (not even inside a function), and importing a library
module changes nothing global."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OURS = {"robots", "envs", "agents", "planners", "mjxrl"}
ALLOWED = {
    "robots": {"robots"},
    "envs": {"robots", "envs"},
    "agents": {"robots", "agents"},
    "planners": {"robots", "planners"},
    "mjxrl": OURS,
}


def _imports(path: Path) -> set[str]:
    """The top-level package of every import in a file, at any depth (functions included)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found & OURS


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_no_module_imports_a_higher_floor_or_a_neighbour(package):
    offending = {
        str(path.relative_to(ROOT)): sorted(_imports(path) - ALLOWED[package])
        for path in sorted((ROOT / package).rglob("*.py"))
        if _imports(path) - ALLOWED[package]
    }
    assert not offending, offending


def _command_imports(path: Path) -> set[str]:
    """The commands of `mjxrl.COMMANDS` that a file imports, at any depth."""
    from mjxrl import COMMANDS

    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[1] for a in node.names if a.name.startswith("mjxrl.") and "." in a.name}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "mjxrl":
                found |= {a.name for a in node.names}
            elif node.module.startswith("mjxrl."):
                found.add(node.module.split(".")[1])
    return found & set(COMMANDS)


def test_commands_are_thin_doors_that_nothing_imports():
    """Each command parses its words and calls the library; no library module and no benchmark imports a
    command (the tests do, to run them in-process); every module with a `__main__` is a command."""
    from mjxrl import COMMANDS

    sources = [p for pkg in (*sorted(OURS), "benchmarks") for p in sorted((ROOT / pkg).rglob("*.py"))]
    offending = {str(p.relative_to(ROOT)): sorted(_command_imports(p)) for p in sources if _command_imports(p)}
    assert not offending, offending
    for path in sorted((ROOT / "mjxrl").glob("*.py")):
        text = path.read_text()
        if path.stem == "__main__":  # `python -m mjxrl`: the overview, and a door to the commands
            continue
        if path.stem in COMMANDS:
            assert "def main(" in text and len(text.splitlines()) <= 90, (path.name, len(text.splitlines()))
        else:
            assert "__main__" not in text, f"{path.name} runs as a command but is not in mjxrl.COMMANDS"


def _run(code: str) -> str:
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}  # as a fresh process would start
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_importing_envs_agents_and_planners_changes_nothing_global():
    code = (
        "import os, jax\n"
        "before = (os.environ.get('XLA_FLAGS'), jax.config.jax_default_matmul_precision)\n"
        "import envs.panda.reach, envs.omni.primitive, agents.sac, agents.ppo, planners.sampling, planners.grid_vi\n"
        "import mjxrl.train, mjxrl.evaluate\n"
        "after = (os.environ.get('XLA_FLAGS'), jax.config.jax_default_matmul_precision)\n"
        "print(before == after, after)\n"
        "from mjxrl import runtime; runtime.configure()\n"
        "print(jax.config.jax_default_matmul_precision)\n"
    )
    lines = _run(code).splitlines()
    assert lines[0].startswith("True"), lines
    assert lines[-1] == "highest"  # what the entry points set


def test_importing_every_module_starts_no_jax_backend():
    """An array made at import time starts XLA's backend, after which `runtime.configure()` can no
    longer set its CPU flags (the commands then ran MJX 400 times slower on the CPU)."""
    code = (
        "import importlib, pkgutil\n"
        "from jax._src import xla_bridge\n"
        "names = []\n"
        "for pkg in ('robots', 'envs', 'agents', 'planners', 'mjxrl'):\n"
        "    path = importlib.import_module(pkg).__path__\n"
        "    names += [pkg] + [m.name for m in pkgutil.walk_packages(path, pkg + '.')]\n"
        "started = []\n"
        "for name in names:\n"
        "    importlib.import_module(name)\n"
        "    if xla_bridge.backends_are_initialized() and not started:\n"
        "        started.append(name)\n"
        "print(len(names), started)\n"
    )
    count, started = _run(code).split(" ", 1)
    assert int(count) > 50 and started.strip() == "[]", started


def test_the_numpy_runtime_imports_without_jax():
    code = "import sys\nsys.modules['jax'] = None\nimport mjxrl, mjxrl.numpy_policy\nprint('ok')\n"
    assert _run(code).strip() == "ok"


def test_a_wheel_installs_whole_and_reproduces_outside_the_checkout(tmp_path):
    """`pip wheel .` then the wheel alone on the path (not the checkout), from a folder outside it: the
    paper tables, scenes, maps and shipped policies are package data, so `reproduce` plans a table (it
    once answered `unknown table 'safety'; tables: `) and the scenes and bundles load."""
    import shutil

    source = tmp_path / "source"  # a copy: setuptools builds in the source tree (build/, *.egg-info)
    skip = shutil.ignore_patterns(".*", "build", "outputs", "runs", "__pycache__", "results", "*.egg-info")
    shutil.copytree(ROOT, source, ignore=skip)
    wheel = [sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "--no-build-isolation", "-q"]
    build = subprocess.run([*wheel, "-w", str(tmp_path)], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr[-2000:]
    (wheel,) = tmp_path.glob("mjxrl-*.whl")
    site = tmp_path / "site"
    install = [
        sys.executable,
        "-m",
        "pip",
        "install",
        "-q",
        "--no-deps",
        "--no-compile",
        "--target",
        str(site),
        str(wheel),
    ]
    assert subprocess.run(install, capture_output=True, text=True).returncode == 0
    away = tmp_path / "elsewhere"
    away.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site), "MJXRL_CACHE_DIR": "none"}
    check = (
        "import mjxrl, envs.panda.scene as s, mjxrl.primitives as q; "
        f"assert mjxrl.__file__.startswith({str(site)!r}), mjxrl.__file__; "
        "s.load('poles'); q.load('no_payload'); print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", check], cwd=away, env=env, capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]
    words = ["table=safety", "scale=smoke", "plan=true", f"runs={away / 'runs'}", f"out={away / 'out'}"]
    out = subprocess.run(
        [sys.executable, "-m", "mjxrl.reproduce", *words], cwd=away, env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "table safety (smoke): 8 cells in 2 program(s)" in out.stdout + out.stderr, out.stdout[-2000:]


def test_the_app_compares_no_protocol_by_name():
    """What the app needs of an evaluation protocol it asks the protocol (`envs.base.Protocol`) or its
    report (`mjxrl.registry.REPORTS`): no module of mjxrl/ compares a protocol's name, so a protocol is
    one file and its registration (tests/test_env_protocol.py adds one)."""
    from mjxrl.evaluation import protocols

    names = {kind.name for kind, _ in protocols()}
    assert {"safety", "primitives", "episodes"} <= names
    found = []
    for path in sorted((ROOT / "mjxrl").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Compare):
                sides = [node.left, *node.comparators]
                hits = [s.value for s in sides if isinstance(s, ast.Constant) and s.value in names]
                found += [f"{path.relative_to(ROOT)}:{node.lineno} compares {h!r}" for h in hits]
    assert not found, found
