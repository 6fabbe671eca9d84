#!/usr/bin/env bash
# Installs the system tools that building and testing the project need on a fresh Debian 12
# machine, and nothing else.
#
# Why these: sundials-sys (used by flex-cvode) compiles its bundled SUNDIALS sources with CMake and runs
# bindgen, which needs libclang *and* clang's built-in headers (stddef.h ...); the `clang` package provides
# both. Debian's libsundials-dev is not used: it pulls ~146 packages (~500 MB) and still needs libclang.
# Chromium (Debian's package) is for one test only: the report of `flex reproduce` opened in a real
# headless browser (crates/flex/tests/cli_reproduce.rs). Figures need no system fonts: the binary
# embeds DejaVu Sans.
#
# Idempotent: when everything (the Python packages below included) is already present it installs
# nothing. Runs as root (apt-get). Called by CI and by the README's fresh-machine command.
set -euo pipefail

missing=""
command -v cmake >/dev/null 2>&1 || missing="$missing cmake"
# bindgen loads libclang.so at build time; the clang binary alone is not enough, nor libclang alone.
# (grep without -q reads all of ldconfig's output, so pipefail never sees a SIGPIPE'd ldconfig.)
{ command -v clang >/dev/null 2>&1 && ldconfig -p | grep -E 'libclang(-[0-9.]+)?\.so' >/dev/null; } || missing="$missing clang"
command -v chromium >/dev/null 2>&1 || missing="$missing chromium"
# The tests that kill a run at each file-system call of its commit (crates/flex/tests/cli_results.rs)
# do it with strace's fault injection.
command -v strace >/dev/null 2>&1 || missing="$missing strace"

if [ -n "$missing" ]; then
    echo "setup.sh: installing:$missing"
    apt-get update -qq
    # $missing is a space-separated package list: word splitting is intended.
    # shellcheck disable=SC2086
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing
    echo "setup.sh: installed:$missing"
else
    echo "setup.sh: cmake, clang, chromium and strace already present; nothing to install"
fi

# The Python bindings (python/, scripts/test.sh): maturin builds them through pip, pytest runs
# their tests, numpy carries their arrays and matplotlib draws the example's figures; all from
# PyPI, into the machine's python3, only when one is missing.
if ! python3 -c "import maturin, pytest, numpy, matplotlib" >/dev/null 2>&1; then
    echo "setup.sh: installing the Python packages: maturin pytest numpy matplotlib"
    python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore "maturin>=1.5,<2" pytest numpy matplotlib
else
    echo "setup.sh: maturin, pytest, numpy and matplotlib already present"
fi
