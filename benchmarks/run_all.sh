#!/usr/bin/env bash
# The whole benchmark suite on the GPU machine, JSON files into ${OUT:-outputs/benchmarks}.
# One 10-minute call a part, on the same card (each ratio compares two runs of one part):
#   bash benchmarks/run_all.sh 1    env overhead over raw mjx.step (1k / 4k / 16k envs); PPO against
#                                   brax PPO (speed, compilation, time to success); planners against OMPL
#   bash benchmarks/run_all.sh 2    SAC against brax SAC, TD3, DDPG at 512 envs (merged with part 1's
#                                   train_throughput.json: copy it to benchmarks/results/ first);
#                                   collision checks; grid value iteration
#   bash benchmarks/run_all.sh 3    SAC against brax SAC at 64 envs (train_throughput_solve.json)
# Each script has its own time bound, so that a slow one leaves the others' files. With today's
# compile times (40-50 s a trainer, plus 30 s of setup for an off-policy one) part 2 needs about
# 530 s; the third part exists until compilation is cut (issue 19's goal: <= 15 s).
set -uo pipefail
cd "$(dirname "$0")/.."
out="${OUT:-outputs/benchmarks}"
mkdir -p "$out"
workers=$(( $(nproc) > 2 ? $(nproc) - 2 : 1 ))
step() {  # seconds, then the command
  local limit=$1; shift
  echo "== $* (at most ${limit} s)"
  local tick=$SECONDS
  timeout -k 10 "$limit" "$@" || echo "!! exit $? after $(( SECONDS - tick )) s: $*"
  echo "== $(( SECONDS - tick )) s"
}
train=(python benchmarks/train_throughput.py --scale gpu_short --out "$out")
case "${1:-all}" in
  1)
    step 90 python benchmarks/env_throughput.py --num-envs 1024 4096 16384 --steps 50 --repeats 2 --out "$out"
    step 240 "${train[@]}" --only ppo brax_ppo
    step 200 python benchmarks/planners_vs_ompl.py --n 1024 --n-ompl 32 --workers "$workers" --out "$out" ;;
  2)
    previous=()
    [ -f benchmarks/results/train_throughput.json ] && previous=(--previous benchmarks/results/train_throughput.json)
    step 480 "${train[@]}" --only sac brax_sac td3 ddpg "${previous[@]}"
    step 30 python benchmarks/collision_throughput.py --out "$out"
    step 60 python benchmarks/grid_vi.py --skip-numpy-1m --out "$out" ;;
  3)
    step 500 python benchmarks/train_throughput.py --scale gpu_solve --only sac brax_sac \
      --name train_throughput_solve --out "$out" ;;
  all)
    bash "$0" 1
    if [ -f "$out/train_throughput.json" ] && ! [ "$out/train_throughput.json" -ef benchmarks/results/train_throughput.json ]; then
      cp "$out/train_throughput.json" benchmarks/results/train_throughput.json
    fi
    bash "$0" 2 && bash "$0" 3 ;;
  *)
    echo "usage: bash benchmarks/run_all.sh [1|2|3|all]" >&2; exit 2 ;;
esac
