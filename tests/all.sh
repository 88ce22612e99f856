#!/usr/bin/env bash
# Runs every test of excav: formatting, clippy, the Rust suite (unit, integration,
# CLI on the real binary, doctests), and the Python
# suite against a freshly built wheel in a private venv. One command, from any
# directory:   bash tests/all.sh
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

step() { printf '\n==> %s\n' "$*"; }

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy (all targets, warnings are errors)"
cargo clippy --workspace --all-targets -- -D warnings

step "cargo test (Rust: core, CLI, facade, doctests)"
cargo test

cargo build --release -p excav-cli  # the binary tests/python/test_mcap.py runs
step "benchmarks build and run once (cargo bench -- --test; times nothing)"
cargo bench --bench excav -- --test

step "Python: venv, wheel (maturin), pytest"
venv="$root/target/test-venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet "maturin>=1.9.4,<2" pytest mcap jsonschema \
  numpy matplotlib "dask[distributed]" pandas ray pin mypy gymnasium
rm -rf "$root/target/wheels"
"$venv/bin/maturin" build --release --quiet -m crates/excav-py/Cargo.toml -o "$root/target/wheels"
"$venv/bin/python" -m pip install --quiet --force-reinstall --no-deps "$root"/target/wheels/excav-*.whl
(cd "$root/tests/python" && "$venv/bin/python" -m pytest -W error -q .)

step "all tests passed"
