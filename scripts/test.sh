#!/usr/bin/env bash
# The whole test suite, on a fresh machine or an old one: installs the system tools the build
# needs (scripts/setup.sh, idempotent), then runs every test of the workspace, the Rust examples
# and the Python bindings' tests.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo test --workspace "$@"
# The Rust examples (crates/flex-pmp/examples; cargo test built them), at cheap settings: a
# task simulated, a quick optimisation with a progress observer, a model built in code.
cargo run -q -p flex-pmp --example simulate_task
cargo run -q -p flex-pmp --example optimize_task -- tasks/testbed-task1.toml 15 2
cargo run -q -p flex-pmp --example model_in_code
# The Python bindings (python/): pip builds them with maturin in the dev profile of the test
# build above, so that only the extension itself and PyO3 compile (~1 min; the default release
# profile would rebuild everything with fat LTO), then pytest, whose comparisons with the
# command line run the flex binary that cargo test built.
MATURIN_PEP517_ARGS="--profile dev" python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore \
    --no-build-isolation ./python
FLEX_BIN=target/debug/flex python3 -m pytest -q python/tests
