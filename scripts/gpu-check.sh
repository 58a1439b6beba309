#!/usr/bin/env bash
# One-shot GPU check for a machine with a real GPU: build, list adapters, run the GPU-path
# tests (parity vs the CPU f64 reference, dispatch split, guards, layout) and
# `quadtune-gpu bench` (every backend, both update modes). Everything goes to stdout and to
# $OUT (or ./gpu-check-out) as text files.
#
#   scripts/gpu-check.sh                 # full run (about 5-10 minutes on a recent GPU)
#   QT_BENCH_SIZES=256,4096 scripts/gpu-check.sh
#
# CI=1 makes a missing adapter a test failure instead of a skip; it is set here because
# the point of this script is to exercise a GPU.
set -uo pipefail
cd "$(dirname "$0")/.."
out="${OUT:-gpu-check-out}"
mkdir -p "$out"
export CI="${CI:-1}"
export RUST_BACKTRACE=1
status=0

step() { echo; echo "=== $* ==="; }

step "machine"
{ uname -a; nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>/dev/null || true;
  vulkaninfo --summary 2>/dev/null | sed -n '/Devices:/,$p' || true; nproc; } | tee "$out/machine.txt"

step "build"
cargo build --release --all-targets 2>&1 | tail -5 | tee "$out/build.txt" || status=1

step "info"
./target/release/quadtune-gpu info --backend gpu 2>&1 | tee "$out/info.txt"
./target/release/quadtune-gpu info 2>&1 | tee -a "$out/info.txt"

step "simulate: paper NLPID, gpu vs cpu"
./target/release/quadtune-gpu simulate --backend gpu --json 2>/dev/null > "$out/simulate-gpu.json" || status=1
./target/release/quadtune-gpu simulate --backend reference --json 2>/dev/null > "$out/simulate-cpu.json" || status=1
grep -h '"opi"' "$out"/simulate-*.json | tee "$out/simulate-opi.txt"

step "GPU tests"
for t in gpu_layout gpu_guards gpu_parity gpu_cli; do
  timeout 900 cargo test --release --test it "$t::" -- --nocapture --test-threads 1 2>&1 \
    | grep -v XDG_RUNTIME_DIR | tee "$out/test-$t.txt"
  [ "${PIPESTATUS[0]}" -eq 0 ] || status=1
done

step "benchmark"
# The GPU at every size; the CPU rows are skipped where they would pass the budget.
timeout 1800 ./target/release/quadtune-gpu bench \
  --sizes "${QT_BENCH_SIZES:-256,1024,4096,16384,65536}" --budget-s "${QT_BENCH_BUDGET_S:-60}" \
  --host-sizes 2>&1 | tee "$out/bench.txt" || status=1

step "done (status $status); results in $out/"
exit "$status"
