#!/usr/bin/env bash
# Re-runs everything docs/results.md reports, with the release binary and default settings,
# into one directory per run under OUT (default: results/), and prints each run's costs and
# wall time. About 5 minutes on one core of the project's machine.
#
#   bash scripts/results.sh [OUT]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-results}
cargo build --release -p flex
flex=target/release/flex
mkdir -p "$out"

run() {
    local name=$1
    shift
    echo "== $name: flex $*" >&2
    "$flex" "$@" --out "$out/$name" > "$out/$name.log" 2>&1 || {
        echo "$name failed: see $out/$name.log" >&2
        return 1
    }
    tail -n 2 "$out/$name.log" | head -n 1
}

run remspatial-polynomial simulate tasks/remspatial.toml --trajectory polynomial
run remspatial-optimal optimize tasks/remspatial.toml --init polynomial
run remspatial-coupling-map optimize tasks/remspatial.toml --init coupling-map
run testbed-task1 compare tasks/testbed-task1.toml --perturb 'elbow.hinge.stiffness=±20%'
run testbed-task2 compare tasks/testbed-task2.toml --perturb 'elbow.hinge.stiffness=±20%'
run remspatial-compare compare tasks/remspatial.toml
run testbed-task1-coupling-map optimize tasks/testbed-task1.toml --init coupling-map
run laura-sara-polynomial simulate tasks/laura-sara.toml --trajectory polynomial
run laura-sara-optimal optimize tasks/laura-sara.toml
run laura-sara-coupling-map optimize tasks/laura-sara.toml --init coupling-map
