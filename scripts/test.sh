#!/usr/bin/env bash
# Runs every test of the project on a fresh machine: installs what it needs, builds, tests.
# This is the README's single test command; .ci/run calls it.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
    echo "error: cargo (Rust toolchain) not found; install it with rustup" >&2
    exit 1
fi

# Rust: library, CLI, doc tests, property tests, bad-URDF cases, reference vectors.
cargo test --workspace --locked
# The benchmarks must keep compiling (they are run by hand: cargo bench -p brace-control).
cargo build --locked --benches -p brace-control
