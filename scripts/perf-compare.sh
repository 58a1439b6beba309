#!/usr/bin/env bash
# The Rust evaluators against the JAX peer, measured back to back in one run (the ratios
# docs/performance.md reports): population 4096, step scenario, T = 10 s, dt = 1 ms, both
# update modes, the default reading. Run it on a machine with nothing else running.
#
#   scripts/perf-compare.sh            # needs jax: python3 -m venv /tmp/jaxenv && /tmp/jaxenv/bin/pip install jax
#   PY=/path/to/python scripts/perf-compare.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PY:-/tmp/jaxenv/bin/python}"
N="${N:-4096}"
cargo build --release --quiet
./target/release/quadtune-gpu bench --horizon 10 --dt 0.001 \
  --sizes "$N" --backends reference,cpu --budget-s 1000 --host-sizes
"$PY" benches/peers/jax_peer.py --population "$N" --horizon 10 --dt 1e-3 --mode both
