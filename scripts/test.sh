#!/usr/bin/env bash
# The project's checks, in order, stopping at the first failure: that the CLI's and the
# wheel's builds share their dependencies, the Rust tests (the GPU tests run on lavapipe
# where there is no GPU), formatting, clippy, the API docs, and the Python package in a
# fresh virtual environment (pytest and the examples). Each step prints its wall time. `.ci/run` calls this after installing the system packages.
#
#   bash scripts/test.sh
#
# Every step builds with the release profile and the same RUSTFLAGS in one target directory,
# and workspace-hack/ gives the shared dependencies one feature set (checked first), so that
# a dependency compiled for the tests is not compiled again for the Python wheel
# (docs/design/ci.md).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

# Mesa's device-select layer prints "XDG_RUNTIME_DIR is invalid" on every adapter probe
# without a runtime dir; the test harnesses open GPU contexts in-process, so they get one.
if [ -z "${XDG_RUNTIME_DIR:-}" ] || [ ! -d "$XDG_RUNTIME_DIR" ]; then
  XDG_RUNTIME_DIR="$(mktemp -d)"
  export XDG_RUNTIME_DIR
  chmod 700 "$XDG_RUNTIME_DIR"
fi

checks=(
  'bash scripts/feature-union-check.sh'
  'cargo test --release'
  'cargo fmt --all --check'
  'cargo clippy --release --workspace --all-targets -- -D warnings'
  'RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps --lib'
  'bash scripts/python-ci.sh'
)

total_start=$SECONDS
for cmd in "${checks[@]}"; do
  printf '\n=== test.sh: %s\n' "$cmd"
  start=$SECONDS
  if ! bash -euo pipefail -c "$cmd"; then
    printf '\n=== test.sh: FAILED after %ss: %s\n' "$((SECONDS - start))" "$cmd" >&2
    exit 1
  fi
  printf '=== test.sh: %ss: %s\n' "$((SECONDS - start))" "$cmd"
done
printf '\n=== test.sh: all checks passed in %ss\n' "$((SECONDS - total_start))"
