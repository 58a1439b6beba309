#!/usr/bin/env bash
# Checks that workspace-hack/Cargo.toml still enables every feature that quadtune-gpu's build
# (the tests, the CLI) and quadtune-python's build (the wheel) would otherwise enable
# differently in a shared dependency: such a crate, and all above it, would be compiled twice
# in CI. Prints the crates whose features differ, with both sets, and exits 1.
#
#   bash scripts/feature-union-check.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

features() {
  cargo tree --locked -p "$1" -e "$2" --prefix none -f '{p} {f}' | grep -v ' feature ' | sort -u
}
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
features quadtune-gpu features,normal,build,dev > "$work/cli"
features quadtune-python features,normal,build > "$work/wheel"
python3 - "$work/cli" "$work/wheel" <<'PYEOF'
import sys

def load(path):
    crates = {}
    for line in open(path):
        # "name vX.Y.Z [(path)] feature,list [(*)]"
        parts = line.split()
        if len(parts) < 2:
            continue
        rest = [p for p in parts[2:] if not p.startswith("(")]
        crates[f"{parts[0]} {parts[1]}"] = rest[0] if rest else ""
    return crates

cli, wheel = load(sys.argv[1]), load(sys.argv[2])
if not cli.keys() & wheel.keys():
    sys.exit("feature-union-check: cargo tree listed no shared crate")
# quadtune-gpu itself has different features by design (cli, testing for the tests).
diff = [c for c in sorted(cli.keys() & wheel.keys())
        if cli[c] != wheel[c] and not c.startswith("quadtune-gpu ")]
for c in diff:
    print(f"{c}: the tests and the CLI enable [{cli[c]}], the wheel [{wheel[c]}]")
if diff:
    print("feature-union-check: add the union of each crate's features to "
          "workspace-hack/Cargo.toml", file=sys.stderr)
    sys.exit(1)
print(f"feature-union-check: the {len(cli.keys() & wheel.keys())} shared crates have one feature set")
PYEOF
