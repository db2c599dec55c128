#!/usr/bin/env bash
# Every GPU figure of the project, one part a 10-minute call, most valuable first:
#   bash benchmarks/gpu.sh speed        env overhead over raw mjx.step (1k / 4k / 16k envs); our PPO and SAC
#                                       against brax's PPO and SAC (same env, envs, networks, update-to-data ratio)
#   bash benchmarks/gpu.sh compile      setup and compilation of a training program's pieces
#                                       (compile_profile.py); the batched planners against OMPL; collision
#                                       checks; grid value iteration
#   bash benchmarks/gpu.sh safety       the thesis' safety table at the gpu scale (four programs of 18 lanes)
#   bash benchmarks/gpu.sh smoothness   the thesis' smoothness grid at the gpu scale
#   bash benchmarks/gpu.sh primitives   the navigation paper's Table 1, three rows
#   bash benchmarks/gpu.sh navigation   256 runs a map on the lab and office maps, the primitives part's
#                                       policy (the shipped bundle until that part has finished a run)
#   bash benchmarks/gpu.sh tmp_rl       TMP-RL at 50 runs x 40 episodes, every move in the physics
#   bash benchmarks/gpu.sh more         TD3 and DDPG at the speed part's sizes (merged into its
#                                       train_throughput.json); SAC against brax SAC at 64 envs, 8 updates a
#                                       step (train_throughput_solve.json)
#   bash benchmarks/gpu.sh next         the parts above whose figures are missing, in order, while the call
#                                       has time (a part that leaves its figures missing twice ends it)
#   bash benchmarks/gpu.sh status       which figures exist (and of which card, when) and which are missing;
#                                       the checkout's benchmarks/results count where a GPU measured them in
#                                       the last GPU_FRESH_DAYS (default 3; a table's at any age), so a fresh
#                                       machine goes on from them; a table a GPU left unfinished goes on from
#                                       its checkout JSON's evaluated cells
# A call's seconds (GPU_CALL_S, default 560: a call is 600 s, less the install and the copy back) bound
# every step; a step that would start with under 20 s left is skipped. State that outlives a call of the
# same warm machine lives in $MJXRL_GPU_STATE (default /tmp/mjxrl_gpu, outside the checkout that
# travels): results/ (every JSON as written), runs/ (the tables' run directories). A table part stops
# at a chunk boundary before its call's end (time_limit=) and the same part continues it in the next
# call. Each JSON is copied to $OUT (default: the state's out/) as soon as its step ends, so a call cut
# short returns what it measured. A table's planned sets (the smoothness protocol's RRT and PRM paths)
# come back as <table>_plans.tgz beside its JSON: commit both, and a fresh machine plans none again. The
# cells a call leaves mid-program come back as <table>_runs.tgz (their latest checkpoints, where they fit
# what a call returns): put it in the checkout's git-ignored .gpu_carry/ (MJXRL_GPU_CARRY), carried with
# the next call, and a fresh machine trains them on from there.
# SMOKE=1 runs every part at tiny sizes (tests/test_gpu_script.py);
# GPU_DRY=1 prints each step with its bound instead of running it.
set -uo pipefail
cd "$(dirname "$0")/.."
state=${MJXRL_GPU_STATE:-/tmp/mjxrl_gpu}
out=${OUT:-$state/out}
results="$state/results"
runs="$state/runs"
smoke=${SMOKE:-0}
# the call's end, shared by the parts that `next` runs one after another
export GPU_CALL_END=${GPU_CALL_END:-$(( $(date +%s) + ${GPU_CALL_S:-560} ))}
mkdir -p "$results" "$runs" "$out"
export PYTHONUNBUFFERED=1
workers=$(( $(nproc) > 2 ? $(nproc) - 2 : 1 ))

left() { echo $(( GPU_CALL_END - $(date +%s) )); }
publish() {  # copy the state's figures of the names given to $OUT (at most 8 files come back a call)
  local name
  for name in "$@"; do
    [ -f "$results/$name" ] && cp "$results/$name" "$out/$name"
  done
  return 0
}
step() {  # the most seconds it may take (capped by what the call has left), then the command
  local limit=$1; shift
  local have; have=$(left)
  (( limit > have )) && limit=$have
  if (( limit < 20 )); then echo "!! skipped, ${limit} s left in this call: $*"; return 0; fi
  if [ "${GPU_DRY:-0}" = 1 ]; then echo "== would run: $* (at most ${limit} s)"; return 0; fi
  echo "== $* (at most ${limit} s)"
  local tick=$SECONDS
  timeout -k 10 "$limit" "$@" || echo "!! exit $? after $(( SECONDS - tick )) s: $*"
  echo "== $(( SECONDS - tick )) s"
}
table() {  # NAME: the table at this scale, continued from the state's runs/, stopped before the call ends
  local scale=gpu; (( smoke )) && scale=smoke
  local suffix=""; (( smoke )) && suffix=_smoke
  # a fresh machine goes on from the checkout's JSON of a GPU that did not finish the table: the cells it
  # holds evaluated are kept; the others train here again (pending: their runs died with that machine)
  local shipped=${MJXRL_GPU_SHIPPED:-benchmarks/results}/$1$suffix.json
  if [ ! -f "$results/$1$suffix.json" ] && [ -f "$shipped" ]; then
    python - "$shipped" "$results/$1$suffix.json" <<'PY' || true
import json
import sys

record = json.load(open(sys.argv[1]))
cells = record.get("cells") or []
unfinished = [c for c in cells if c.get("evaluation") is None]
if record.get("device", {}).get("platform") != "gpu" or not unfinished:
    sys.exit(1)
for cell in unfinished:
    cell["status"] = "pending"
json.dump(record, open(sys.argv[2], "w"), indent=1)
print(f"== going on from {sys.argv[1]}: {len(cells) - len(unfinished)} evaluated cells kept, {len(unfinished)} to train")
PY
  fi
  # the cells a GPU left mid-program (checkpoints, no evaluation), carried from that machine in the
  # checkout's git-ignored $MJXRL_GPU_CARRY (default .gpu_carry): they train on from their checkpoints
  # here, not from zero (the primitives table's programs take three 10-minute calls each)
  local cells="$runs/$1/$scale" kept_runs="$1${suffix}_runs.tgz"
  local carried_runs=${MJXRL_GPU_CARRY:-.gpu_carry}/$kept_runs
  if [ ! -d "$cells" ] && [ -f "$carried_runs" ]; then
    mkdir -p "$cells" && tar -xzf "$carried_runs" -C "$cells" && echo "== unfinished cells from $carried_runs: $(find "$cells" -name checkpoints -type d | wc -l)"
  fi
  # the planners' paths a GPU solved for this table's protocol (the smoothness table's RRT and PRM:
  # 1-2 min a configuration set of 500 on an H200, nine sets), kept in the checkout as one archive
  local plans="$runs/$1/$scale/plans" kept="$1${suffix}_plans.tgz"
  local shipped_plans=${MJXRL_GPU_SHIPPED:-benchmarks/results}/$kept
  if [ ! -d "$plans" ] && [ -f "$shipped_plans" ]; then
    mkdir -p "$plans" && tar -xzf "$shipped_plans" -C "$plans" && echo "== $(ls "$plans" | wc -l) planned sets from $shipped_plans"
  fi
  # a chunk boundary, then its save, the evaluation of what finished, the tables: the smoothness
  # protocol solves its 500 configurations with RRT and PRM on a fresh machine (36 SAC cells: training
  # ended at 440 s of a 530 s call, and its protocol was cut short in the planners, H100, 2026-12-24)
  local reserve=90; [ "$1" = smoothness ] && reserve=240
  local stop=$(( $(left) - reserve ))
  (( stop < 30 )) && stop=30
  # the table's files go to $OUT as they are written (atomically), so a call the device cuts short
  # still returns every cell evaluated before it
  ( while sleep 15; do publish "$1$suffix.json" "$1$suffix.md"; keep_plans "$plans" "$kept"; done ) &
  local watcher=$!
  step "$(left)" python -m mjxrl.reproduce "table=$1" "scale=$scale" "runs=$runs" "out=$results" "time_limit=$stop"
  kill "$watcher" 2>/dev/null; wait "$watcher" 2>/dev/null
  keep_plans "$plans" "$kept"
  keep_runs "$cells" "$kept_runs"
  publish "$1$suffix.json" "$1$suffix.md" "$1${suffix}_curves.png"
}
keep_runs() {  # DIR NAME: DIR's unfinished cells (each with its latest checkpoint alone) as $results/NAME,
  # then to $OUT, where they fit what a call returns (15 MiB: an on-policy table's; an off-policy cell's
  # checkpoint holds its replay buffer); none unfinished, or too large: no archive
  local dir=$1 name=$2
  rm -f "$results/$name" "$out/$name"
  [ -d "$dir" ] || return 0
  python - "$dir" "$results/$name" <<'PY' || return 0
import sys
import tarfile
from pathlib import Path

root, target = Path(sys.argv[1]), Path(sys.argv[2])
files, kept = [], 0
for checkpoints in sorted(root.glob("**/checkpoints")):
    cell = checkpoints.parent
    steps = [p for p in checkpoints.iterdir() if p.is_dir() and p.name.isdigit()]
    if (cell / "evaluation.json").is_file() or not steps:
        continue
    latest, kept = max(steps, key=lambda p: int(p.name)), kept + 1
    files += [p for p in cell.rglob("*") if p.is_file() and (checkpoints not in p.parents or latest in p.parents)]
if not files:
    sys.exit(1)
size = sum(p.stat().st_size for p in files)
if size > 15 * 2**20:
    print(f"== the unfinished cells' runs are {size / 2**20:.0f} MiB, over what a call returns: not kept")
    sys.exit(1)
tmp = target.with_name(target.name + ".tmp")
with tarfile.open(tmp, "w:gz") as tar:
    for p in files:
        tar.add(p, arcname=str(p.relative_to(root)))
tmp.replace(target)
print(f"== {kept} unfinished cells kept as {target.name} ({size / 2**20:.1f} MiB)")
PY
  publish "$name"
}
keep_plans() {  # DIR NAME: the solved sets of DIR (whole files only) as $results/NAME, then to $OUT
  local dir=$1 name=$2
  [ -d "$dir" ] && [ -n "$(ls "$dir"/*.npz 2>/dev/null)" ] || return 0
  tar -czf "$results/$name.tmp" -C "$dir" --exclude '*.tmp*' . && mv "$results/$name.tmp" "$results/$name"
  publish "$name"
}

if (( smoke )); then
  envs=(--num-envs 8 --steps 2 --repeats 1); train_scale=smoke; solve_scale=smoke; profile=(--num-envs 4)
  planners=(--sets panda --n 4 --n-ompl 2 --workers 1 --time-limit 0.2); collisions=(--boxes 1 --batch 64 --numpy-batch 64)
  grid=(--skip-numpy-1m); nav_runs=2; tmp=(--runs 2 --episodes 4 --max-primitives 4)
else
  envs=(--num-envs 1024 4096 16384 --steps 50 --repeats 2); train_scale=gpu_short; solve_scale=gpu_solve; profile=()
  planners=(--n 1024 --n-ompl 32 --workers "$workers"); collisions=()
  grid=(--skip-numpy-1m); nav_runs=256; tmp=(--runs 50 --episodes 40)
fi

part_speed() {  # train_throughput writes its JSON after each trainer
  step 150 python benchmarks/env_throughput.py "${envs[@]}" --out "$results" --overwrite
  publish env_throughput.json
  step 480 python benchmarks/train_throughput.py --scale "$train_scale" --only ppo brax_ppo sac brax_sac \
    --out "$results" --overwrite
  publish train_throughput.json
}
part_compile() {
  step 260 python benchmarks/compile_profile.py "${profile[@]}" --out "$results" --name compile_profile --overwrite
  publish compile_profile.json
  step 240 python benchmarks/planners_vs_ompl.py "${planners[@]}" --out "$results" --name planners --overwrite
  publish planners.json
  step 75 python benchmarks/collision_throughput.py "${collisions[@]}" --out "$results" --name collision_throughput --overwrite
  publish collision_throughput.json
  step 90 python benchmarks/grid_vi.py "${grid[@]}" --out "$results" --overwrite
  publish grid_vi.json
}
part_navigation() {
  # the primitives part's first no-payload run as a bundle, once it has one; else the shipped library
  local library=mjxrl/bundles
  local run; run=$(find "$runs/primitives" -path '*no_payload/seed0/config.yaml' 2>/dev/null | head -n 1)
  if [ -n "$run" ]; then
    python - "$(dirname "$run")" "$state/bundles/no_payload" <<'PY' && library="$state/bundles"
import sys
from pathlib import Path

from mjxrl import policies

policies.save(Path(sys.argv[1]), Path(sys.argv[2]))
PY
  fi
  step "$(left)" python benchmarks/navigation.py --runs "$nav_runs" --library "$library" --out "$results" --overwrite
  publish navigation.json navigation.png
}
part_more() {
  local previous=()
  [ -f "$results/train_throughput.json" ] && previous=(--previous "$results/train_throughput.json")
  step 300 python benchmarks/train_throughput.py --scale "$train_scale" --only td3 ddpg "${previous[@]}" \
    --out "$results" --overwrite
  publish train_throughput.json
  step 300 python benchmarks/train_throughput.py --scale "$solve_scale" --only sac brax_sac \
    --name train_throughput_solve --out "$results" --overwrite
  publish train_throughput_solve.json
}
part_tmp_rl() {
  step "$(left)" python benchmarks/tmp_rl.py "${tmp[@]}" --out "$results" --overwrite
  publish tmp_rl.json tmp_rl.png
}

status() {  # one line a figure: present (card, date) or missing; `next` reads the first missing part
  python - "$results" "$smoke" <<'PY'
import datetime
import json
import os
import sys
from pathlib import Path

results, smoke = Path(sys.argv[1]), sys.argv[2] == "1"
shipped = Path(os.environ.get("MJXRL_GPU_SHIPPED", "benchmarks/results"))  # a GPU's of the last GPU_FRESH_DAYS count
fresh = datetime.timedelta(days=float(os.environ.get("GPU_FRESH_DAYS", "3")))


def found(name):
    """The figure's file: this machine's state first, else the checkout's if a GPU measured it lately."""
    path = results / name
    if path.is_file() or smoke:
        return path
    try:
        record = json.loads((shipped / name).read_text())
        when = datetime.datetime.fromisoformat(record["date"])
        gpu = record["device"]["platform"] == "gpu"
    except (OSError, KeyError, ValueError, TypeError):
        return path
    table = isinstance(record.get("cells"), list)  # a table's cells do not age as a speed figure does
    recent = datetime.datetime.now(datetime.UTC) - when <= fresh
    return shipped / name if gpu and (table or recent) else path

s = "_smoke" if smoke else ""
parts = {  # part: its figures
    "speed": ["env_throughput.json", "train_throughput.json:ppo,brax_ppo,sac,brax_sac"],
    "compile": ["compile_profile.json", "planners.json", "collision_throughput.json", "grid_vi.json"],
    "safety": [f"safety{s}.json"],
    "smoothness": [f"smoothness{s}.json"],
    "primitives": [f"primitives{s}.json"],
    "navigation": ["navigation.json"],
    "tmp_rl": ["tmp_rl.json"],
    "more": ["train_throughput.json:td3,ddpg", "train_throughput_solve.json"],
}
missing = []
for part, names in parts.items():
    for entry in names:
        name, _, keys = entry.partition(":")  # a file, and the trainers it must hold
        path = found(name)
        if not path.is_file():
            print(f"{part:11s} {name:28s} missing")
            missing.append(part)
            continue
        record = json.loads(path.read_text())
        device = record.get("device", {}).get("device_kind", "?")
        cells = record.get("cells")
        if isinstance(cells, list):  # a table: its cells evaluated
            done = sum(c.get("evaluation") is not None for c in cells)
            extra = f"{done}/{len(cells)} cells evaluated"
            if done < len(cells):
                missing.append(part)
        elif keys:
            lacking = [k for k in keys.split(",") if k not in record.get("results", {})]
            extra = f"lacks {', '.join(lacking)}" if lacking else f"has {keys}"
            if lacking:
                missing.append(part)
        else:
            extra = "done"
        where = "" if path.parent == results else " (the checkout's)"
        print(f"{part:11s} {name:28s} {device}, {record.get('date', '?')[:16]}, {extra}{where}")
print("next: " + (missing[0] if missing else "none"))
PY
}

part=${1:-status}
case "$part" in
  speed) part_speed ;;
  compile) part_compile ;;
  safety | smoothness | primitives) table "$part" ;;
  navigation) part_navigation ;;
  tmp_rl) part_tmp_rl ;;
  more) part_more ;;
  status) status; exit 0 ;;
  next)
    last=""
    while :; do
      part=$(status | tail -n 1 | cut -d' ' -f2)
      if [ "$part" = none ]; then echo "every figure is here"; exit 0; fi
      if [ "$part" = "$last" ]; then echo "== $part is still missing figures; next call continues it"; break; fi
      if (( $(left) < 60 )); then echo "== $(left) s left in this call; next: $part"; break; fi
      echo "== next part: $part"
      bash "$0" "$part" | grep -v '^next: '  # its closing status, less the line this loop reads
      last=$part
    done ;;
  *)
    echo "error: unknown part '$part'; parts: speed, compile, safety, smoothness, primitives, navigation, tmp_rl, more, next, status" >&2
    exit 2 ;;
esac
status
