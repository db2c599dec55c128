"""benchmarks/gpu.sh, the GPU figures' script: its bookkeeping on every run of the suite, and every
part at smoke sizes on this CPU when MJXRL_TEST_GPU_SCRIPT=1 (about half an hour on two cores: run it
before a GPU window, so that none is spent on a script error)."""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "gpu.sh"
FIGURES = {  # part: the files it returns, at smoke sizes
    "speed": ["env_throughput.json", "train_throughput.json"],
    "compile": ["compile_profile.json", "planners.json", "collision_throughput.json", "grid_vi.json"],
    "safety": ["safety_smoke.json", "safety_smoke.md"],
    "smoothness": ["smoothness_smoke.json", "smoothness_smoke.md", "smoothness_smoke_plans.tgz"],
    "primitives": ["primitives_smoke.json", "primitives_smoke.md"],
    "navigation": ["navigation.json"],
    "tmp_rl": ["tmp_rl.json"],
    "more": ["train_throughput.json", "train_throughput_solve.json"],
}


def gpu_sh(tmp_path: Path, *args: str, smoke: bool = True, **env: str) -> subprocess.CompletedProcess:
    environ = {
        **os.environ,
        "MJXRL_GPU_STATE": str(tmp_path / "state"),
        "OUT": str(tmp_path / "out"),
        "SMOKE": "1" if smoke else "0",
        "MJXRL_GPU_SHIPPED": str(tmp_path / "shipped"),  # no figures of the checkout unless a test writes some
        **env,
    }
    return subprocess.run(["bash", str(SCRIPT), *args], env=environ, capture_output=True, text=True, timeout=3600)


def record(path: Path, device: str = "NVIDIA H100", **fields) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"date": "2026-12-21T10:00:00+00:00", "device": {"device_kind": device}, **fields}))


def status(tmp_path: Path, **env: str) -> dict[str, str]:
    """{file: its status line's tail} and {'next': part} of `gpu.sh status`."""
    done = gpu_sh(tmp_path, "status", smoke=False, **env)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    out = {"next": lines[-1].removeprefix("next: ")}
    for line in lines[:-1]:
        part, name, rest = line.split(maxsplit=2)
        out[f"{part}/{name}"] = rest
    return out


def test_status_names_the_first_part_whose_figures_are_missing(tmp_path):
    results = tmp_path / "state" / "results"
    s = status(tmp_path)
    assert s["next"] == "speed" and s["speed/env_throughput.json"] == "missing"
    assert sum(v == "missing" for k, v in s.items() if k != "next") == 13  # every figure of the eight parts

    # the speed part's files, but a call that ended before the SAC pair: the speed part is still next
    record(results / "env_throughput.json")
    record(results / "compile_profile.json")
    record(results / "train_throughput.json", results={"ppo": {}, "brax_ppo": {}})
    s = status(tmp_path)
    assert s["next"] == "speed"
    assert s["speed/train_throughput.json"] == "NVIDIA H100, 2026-12-21T10:00, lacks sac, brax_sac"
    assert s["compile/compile_profile.json"] == "NVIDIA H100, 2026-12-21T10:00, done"

    record(results / "train_throughput.json", results={k: {} for k in ("ppo", "brax_ppo", "sac", "brax_sac")})
    s = status(tmp_path)
    assert s["next"] == "compile"
    assert s["speed/train_throughput.json"] == "NVIDIA H100, 2026-12-21T10:00, has ppo,brax_ppo,sac,brax_sac"
    for name in ("planners", "collision_throughput", "grid_vi"):
        record(results / f"{name}.json")
    # a table with one of its two cells evaluated is not done
    record(results / "safety.json", cells=[{"evaluation": {"rho_find": 1.0}}, {"evaluation": None}])
    s = status(tmp_path)
    assert s["next"] == "safety" and s["safety/safety.json"].endswith("1/2 cells evaluated")

    record(results / "safety.json", cells=[{"evaluation": {}}, {"evaluation": {}}])
    assert status(tmp_path)["next"] == "smoothness"
    for name in ("smoothness", "primitives", "navigation", "tmp_rl", "train_throughput_solve"):
        record(results / f"{name}.json", cells=[{"evaluation": {}}] if name in ("smoothness", "primitives") else None)
    assert status(tmp_path)["next"] == "more"  # the speed part's file lacks TD3 and DDPG
    record(
        results / "train_throughput.json",
        results={k: {} for k in ("ppo", "brax_ppo", "sac", "brax_sac", "td3", "ddpg")},
    )
    assert status(tmp_path)["next"] == "none"
    done = gpu_sh(tmp_path, "next", smoke=False)
    assert done.returncode == 0 and "every figure is here" in done.stdout


def test_next_ends_the_call_when_a_part_leaves_its_figures_missing(tmp_path):
    """A dry run: the speed part's two steps, bounded by what the call has left; it stays missing, so the
    loop ends rather than run it again."""
    done = gpu_sh(tmp_path, "next", smoke=False, GPU_CALL_S="300", GPU_DRY="1")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines.count("== next part: speed") == 1
    would = [line for line in lines if line.startswith("== would run: ")]
    assert [w.split()[4] for w in would] == ["benchmarks/env_throughput.py", "benchmarks/train_throughput.py"]
    assert "--num-envs 1024 4096 16384" in would[0] and "--scale gpu_short" in would[1]
    bounds = [int(w.rsplit("(at most ", 1)[1].split()[0]) for w in would]
    assert bounds[0] == 150 and 280 <= bounds[1] <= 300  # its own 480 s capped by the call's 300
    assert "== speed is still missing figures; next call continues it" in lines


def test_a_part_skips_what_its_call_has_no_time_left_for(tmp_path):
    done = gpu_sh(tmp_path, "speed", GPU_CALL_S="15")
    assert done.returncode == 0, done.stderr
    skipped = [line for line in done.stdout.splitlines() if line.startswith("!! skipped")]
    assert len(skipped) == 2 and all("benchmarks/" in line for line in skipped)  # its two steps, none started
    assert not list((tmp_path / "out").iterdir())


def test_an_unknown_part_is_one_line(tmp_path):
    done = gpu_sh(tmp_path, "bogus")
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.strip().splitlines() == [
        "error: unknown part 'bogus'; parts: speed, compile, safety, smoothness, primitives, navigation, "
        "tmp_rl, more, next, status"
    ]


@pytest.mark.skipif(os.environ.get("MJXRL_TEST_GPU_SCRIPT") != "1", reason="half an hour: MJXRL_TEST_GPU_SCRIPT=1")
@pytest.mark.parametrize("part", list(FIGURES))
def test_every_part_returns_its_figures_at_smoke_sizes(tmp_path_factory, part):
    tmp_path = tmp_path_factory.getbasetemp() / "gpu_script"  # one state for the parts, as on a warm machine
    out = tmp_path / "out"
    for old in out.glob("*") if out.is_dir() else ():
        old.unlink()  # $OUT is emptied before every call
    done = gpu_sh(tmp_path, part)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "!! " not in done.stdout, done.stdout[-3000:]  # no step failed, none skipped
    returned = sorted(p.name for p in out.iterdir())
    assert set(FIGURES[part]) <= set(returned) and len(returned) <= 8, returned
    for name in returned:
        if name.endswith(".json"):
            assert json.loads((out / name).read_text())["device"]["platform"] == "cpu"


def test_status_counts_the_checkouts_figures_a_gpu_measured_lately(tmp_path):
    """A fresh machine's state is empty: the checkout's GPU figures of the last GPU_FRESH_DAYS count as
    done, a CPU's or older ones do not."""
    import datetime

    shipped = tmp_path / "shipped"
    now = datetime.datetime.now(datetime.UTC)
    lately, long_ago = now.isoformat(), (now - datetime.timedelta(days=5)).isoformat()
    gpu = {"platform": "gpu", "device_kind": "NVIDIA H200"}
    (shipped).mkdir()
    (shipped / "env_throughput.json").write_text(json.dumps({"date": lately, "device": gpu}))
    trainers = {k: {} for k in ("ppo", "brax_ppo", "sac", "brax_sac")}
    (shipped / "train_throughput.json").write_text(json.dumps({"date": lately, "device": gpu, "results": trainers}))
    for name in ("compile_profile.json", "planners.json", "collision_throughput.json"):
        (shipped / name).write_text(json.dumps({"date": lately, "device": gpu}))
    (shipped / "grid_vi.json").write_text(json.dumps({"date": long_ago, "device": gpu}))
    s = status(tmp_path)
    assert s["speed/env_throughput.json"].endswith("done (the checkout's)"), s
    assert s["next"] == "compile" and s["compile/grid_vi.json"] == "missing", s  # five days old
    (shipped / "grid_vi.json").write_text(json.dumps({"date": lately, "device": {"platform": "cpu"}}))
    assert status(tmp_path)["next"] == "compile"  # a CPU's figure
    assert status(tmp_path, GPU_FRESH_DAYS="10")["next"] == "compile"  # still the CPU's
    (shipped / "grid_vi.json").write_text(json.dumps({"date": long_ago, "device": gpu}))
    assert status(tmp_path, GPU_FRESH_DAYS="10")["next"] == "safety"
    # a table's cells do not age: a GPU's whole table of long ago is done, one it left unfinished is not
    table = {"date": long_ago, "device": gpu, "cells": [{"evaluation": {"rho_find": 1.0}}]}
    (shipped / "safety.json").write_text(json.dumps(table))
    assert status(tmp_path, GPU_FRESH_DAYS="10")["safety/safety.json"].endswith("1/1 cells evaluated (the checkout's)")
    (shipped / "safety.json").write_text(json.dumps({**table, "cells": [*table["cells"], {"status": "pending"}]}))
    assert status(tmp_path, GPU_FRESH_DAYS="10")["next"] == "safety"


def test_a_table_a_gpu_left_unfinished_goes_on_from_the_checkouts_json(tmp_path):
    """A fresh machine's state has no table: the checkout's JSON of a GPU that did not finish it is
    copied into the state (its evaluated cells kept by `reproduce`); a finished one, or a CPU's, is not."""
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    # a cell that trained there but was not evaluated lost its run with that machine: it trains again
    gone = {"status": "finished", "run_dir": str(tmp_path / "gone"), "evaluation": None}
    cells = [{"evaluation": {"rho_find": 1.0}}, {"status": "pending"}, gone]
    for device, cells_of, copied in (("cpu", cells, False), ("gpu", cells[:1], False), ("gpu", cells, True)):
        state = tmp_path / "state" / "results" / "smoothness_smoke.json"
        state.unlink(missing_ok=True)
        (shipped / "smoothness_smoke.json").write_text(json.dumps({"device": {"platform": device}, "cells": cells_of}))
        done = gpu_sh(tmp_path, "smoothness", GPU_DRY="1")
        assert done.returncode == 0, done.stderr
        assert state.is_file() == copied and ("going on from" in done.stdout) == copied, done.stdout
        assert "== would run: python -m mjxrl.reproduce table=smoothness scale=smoke" in done.stdout
        if copied:
            kept = json.loads(state.read_text())["cells"]
            assert [c.get("status") for c in kept] == [None, "pending", "pending"]
            assert kept[0]["evaluation"] == {"rho_find": 1.0}
            assert "1 evaluated cells kept, 2 to train" in done.stdout


def test_a_tables_planned_sets_travel_with_the_checkout(tmp_path):
    """The smoothness protocol's planned sets come back as one archive beside the table's JSON, and a
    fresh machine unpacks the checkout's before the table goes on (no set is planned twice)."""
    import tarfile

    shipped, planned = tmp_path / "shipped", tmp_path / "planned"
    shipped.mkdir()
    planned.mkdir()
    (planned / "rrt_0123.npz").write_bytes(b"paths")
    with tarfile.open(shipped / "smoothness_smoke_plans.tgz", "w:gz") as tar:
        tar.add(planned / "rrt_0123.npz", arcname="rrt_0123.npz")
    done = gpu_sh(tmp_path, "smoothness", GPU_DRY="1")
    assert done.returncode == 0, done.stderr
    assert "1 planned sets from" in done.stdout, done.stdout
    assert (tmp_path / "state" / "runs" / "smoothness" / "smoke" / "plans" / "rrt_0123.npz").read_bytes() == b"paths"
    with tarfile.open(tmp_path / "out" / "smoothness_smoke_plans.tgz") as tar:
        assert [m.name.removeprefix("./") for m in tar.getmembers() if m.isfile()] == ["rrt_0123.npz"]


def test_the_cells_a_call_leaves_mid_program_travel_to_the_next_machine(tmp_path):
    """A table's unfinished cells (checkpoints, no evaluation) come back as one archive holding each one's
    latest checkpoint; an evaluated cell's run does not travel. A fresh machine given the archive in
    MJXRL_GPU_CARRY unpacks it where the table's runs live before the table goes on."""
    import tarfile

    cells = tmp_path / "state" / "runs" / "smoothness" / "smoke" / "panda" / "sac"
    left, done = cells / "const_0.2" / "seed0", cells / "joint_1.0" / "seed0"
    for cell in (left, done):
        for step in ("10", "20"):
            (cell / "checkpoints" / step).mkdir(parents=True)
            (cell / "checkpoints" / step / "state").write_bytes(step.encode())
        (cell / "metrics.csv").write_text("env_steps\n10\n20\n")
    (done / "evaluation.json").write_text("{}")
    first = gpu_sh(tmp_path, "smoothness", GPU_DRY="1")
    assert first.returncode == 0, first.stderr
    assert "== 1 unfinished cells kept as smoothness_smoke_runs.tgz" in first.stdout, first.stdout
    with tarfile.open(tmp_path / "out" / "smoothness_smoke_runs.tgz") as tar:
        names = sorted(m.name for m in tar.getmembers() if m.isfile())
    assert names == ["panda/sac/const_0.2/seed0/checkpoints/20/state", "panda/sac/const_0.2/seed0/metrics.csv"]
    carry = tmp_path / "carry"
    carry.mkdir()
    (tmp_path / "out" / "smoothness_smoke_runs.tgz").replace(carry / "smoothness_smoke_runs.tgz")
    fresh = tmp_path / "fresh"
    again = gpu_sh(fresh, "smoothness", GPU_DRY="1", MJXRL_GPU_CARRY=str(carry))
    assert again.returncode == 0, again.stderr
    assert "unfinished cells from" in again.stdout, again.stdout
    unpacked = fresh / "state" / "runs" / "smoothness" / "smoke" / "panda" / "sac" / "const_0.2" / "seed0"
    assert (unpacked / "checkpoints" / "20" / "state").read_bytes() == b"20"
    assert not (unpacked / "checkpoints" / "10").exists()
