#!/usr/bin/env bash
# The whole benchmark suite in one GPU call: JSON files into ${OUT:-benchmarks/results}.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${OUT:-benchmarks/results}"
mkdir -p "$out"
python benchmarks/env_throughput.py --out "$out"
