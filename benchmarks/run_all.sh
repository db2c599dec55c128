#!/usr/bin/env bash
# The whole benchmark suite on the GPU machine, JSON files into ${OUT:-benchmarks/results}.
# It runs in two parts (one call each, same warm machine) to stay within a call's time limit:
#   bash benchmarks/run_all.sh 1    env throughput, PPO against brax PPO
#   bash benchmarks/run_all.sh 2    SAC against brax SAC, TD3, DDPG; merged with part 1's JSON
# Part 2 reads part 1's train_throughput.json from benchmarks/results/ (copy it there first).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${OUT:-benchmarks/results}"
mkdir -p "$out"
case "${1:-all}" in
  1)
    python benchmarks/env_throughput.py --out "$out"
    python benchmarks/train_throughput.py --only ppo brax_ppo --out "$out" ;;
  2)
    python benchmarks/train_throughput.py --only sac brax_sac td3 ddpg --out "$out" \
      --previous benchmarks/results/train_throughput.json ;;
  all)
    python benchmarks/env_throughput.py --out "$out"
    python benchmarks/train_throughput.py --out "$out" ;;
esac
