#!/usr/bin/env bash
# Builds, then runs the quick benchmarks: MPPI (cartpole, walker), training, oracle planners (cartpole, walker,
# humanoid with reduced sample counts). Results in bench/results/. The results tables: bench/table.py --task cartpole (or walker).
set -euo pipefail
ROOT="$(cd -P "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
cd "$ROOT"
BIN="$ROOT/.catkin_ws/devel/lib/hsbc_alignment"
mkdir -p bench/results
"$BIN/hsbc_bench_mppi" task=cartpole steps=20
"$BIN/hsbc_bench_mppi" task=walker steps=5
"$BIN/hsbc_bench_train" task=cartpole threads=2
"$BIN/hsbc_bench_oracle" task=cartpole
"$BIN/hsbc_bench_oracle" task=walker steps=250 samples=512 horizon=30
"$BIN/hsbc_bench_oracle" task=humanoid steps=150 samples=256 horizon=25
