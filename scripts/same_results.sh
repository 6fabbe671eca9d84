#!/usr/bin/env bash
# Checks that two builds of flex give the same results, bit for bit: every command that writes
# a result (simulate of the six tasks' quintics and of the three shapers, modes of every
# model, short optimisations in both modes, a Coupling Map with its planned path, an emulated
# experiment) is run by each, and every file they write is compared byte for byte — but
# summary.json's wall times and paths, and the checkpoint (whose fingerprint hashes the
# build's option set). For a refactor that must not change a number:
#   bash scripts/same_results.sh OLD/flex NEW/flex
# Exit 0: the same; 1: a difference (listed).
set -euo pipefail
cd "$(dirname "$0")/.."
old=$1
new=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
run() {
    local f=$1 o=$2
    mkdir -p "$o"
    for t in remspatial remgravity-slow remgravity-fast laura-sara testbed-task1 testbed-task2; do
        "$f" simulate "tasks/$t.toml" --trajectory polynomial --out "$o/sim-$t" 2>/dev/null
    done
    for s in zv zvd ei; do
        "$f" simulate tasks/testbed-task1.toml --trajectory "$s" --out "$o/sim-$s" 2>/dev/null
    done
    for m in testbed testbed-urdf remspatial remgravity laura-sara; do
        "$f" modes "models/$m.toml" >"$o/modes-$m.txt" 2>&1
    done
    "$f" optimize tasks/testbed-task1.toml --knots 15 --init polynomial --max-iters 3 --out "$o/opt-free" 2>/dev/null
    "$f" optimize tasks/testbed-task2.toml --knots 15 --constrained --init polynomial --max-iters 3 \
        --out "$o/opt-line" 2>/dev/null
    "$f" coupling-map tasks/testbed-task1.toml --joints 1,2 --grid 31 --plan --out "$o/cmap" 2>/dev/null
    "$f" run-experiment tasks/testbed-task1.toml --trajectory "$o/sim-testbed-task1/trajectory.csv" \
        --out "$o/exp" >/dev/null 2>&1
}
run "$old" "$work/a"
run "$new" "$work/b"
python3 - "$work/a" "$work/b" <<'PY'
import json, os, sys
a, b = sys.argv[1], sys.argv[2]
def strip(d):
    if isinstance(d, dict):
        return {k: strip(v) for k, v in d.items() if k not in ("wall_s", "trajectory")}
    if isinstance(d, list):
        return [strip(v) for v in d]
    return d
files, differ = 0, []
for root, _, names in os.walk(a):
    for n in names:
        p = os.path.join(root, n)
        rel = os.path.relpath(p, a)
        q = os.path.join(b, rel)
        if n == "checkpoint.json":
            continue
        files += 1
        if not os.path.exists(q):
            differ.append(rel + " (missing in the second build's)")
        elif n == "summary.json":
            if strip(json.load(open(p))) != strip(json.load(open(q))):
                differ.append(rel)
        elif open(p, "rb").read() != open(q, "rb").read():
            differ.append(rel)
print(f"{files} files compared, {len(differ)} differ")
for d in differ:
    print("  " + d)
sys.exit(1 if differ else 0)
PY
