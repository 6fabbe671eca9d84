#!/usr/bin/env bash
# The whole test suite, on a fresh machine or an old one: installs the system tools the build
# needs (scripts/setup.sh, idempotent), then runs every test of the workspace.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo test --workspace "$@"
