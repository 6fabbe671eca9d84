#!/usr/bin/env bash
# Every thesis experiment flex covers, and the report of them: `flex reproduce` (docs/commands.md).
#   bash scripts/results.sh [OUT]      (default OUT: results/; the report is OUT/report.html)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release -p flex -- reproduce --out "${1:-results}"
