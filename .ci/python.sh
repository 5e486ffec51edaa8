#!/usr/bin/env bash
# The Python package (python/): lint its crate, build and install it by pip in a venv (a PEP 517
# build through maturin, as a user's `pip install ./python`), and run pytest against the
# `softilc` command line built by `cargo test --workspace` (SOFTILC_BIN). Anything missing
# (python3, venv, pip, the command line) is a failure, never a skip.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
TARGET=${CARGO_TARGET_DIR:-target}
case $TARGET in /*) ;; *) TARGET=$ROOT/$TARGET ;; esac
VENV=$TARGET/python-venv
die() { echo "python.sh: FAIL: $*" >&2; exit 1; }
command -v python3 >/dev/null || die "python3 not found"
export SOFTILC_BIN=${SOFTILC_BIN:-$TARGET/debug/softilc}
[ -x "$SOFTILC_BIN" ] || die "the softilc command line is not at $SOFTILC_BIN (cargo build -p softilc)"

cargo fmt --manifest-path python/Cargo.toml -- --check
# Release, as the wheel is built: the lint reuses the wheel's dependency builds.
cargo clippy --manifest-path python/Cargo.toml --release --locked --all-targets -- -D warnings

python3 -m venv "$VENV" || die "python3 -m venv failed (Debian: apt-get install python3-venv)"
"$VENV/bin/python" -m pip install --quiet --upgrade pip
"$VENV/bin/python" -m pip install --quiet "numpy>=1.20" "pytest>=7"
"$VENV/bin/python" -m pip install ./python
"$VENV/bin/python" -c "import softilc; print('softilc', softilc.__version__, 'from', softilc.__file__)"
cd "$ROOT"
"$VENV/bin/python" -m pytest -q python/tests
