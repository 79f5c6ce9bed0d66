#!/bin/sh
# Builds the PyO3 module of python/src/lib.rs and runs python/test_mpc.py against it.
# Needs python3 (any CPython >= 3.8); not part of `cargo test --workspace` (PyO3 is not built
# there), so run it by hand or in a separate CI job:  sh python/run_test.sh
set -eu
here=$(cd "$(dirname "$0")" && pwd)
cargo build --release --manifest-path "$here/Cargo.toml"
lib="$here/target/release/libmpc_python.so"
[ -f "$lib" ] || lib="$here/target/release/libmpc_python.dylib"
out=$(mktemp -d)
cp "$lib" "$out/mpc_python.so"
PYTHONPATH="$out" python3 "$here/test_mpc.py"
