#!/usr/bin/env bash
# Runs every test of the project on a fresh machine: installs what it needs, builds, tests.
# This is the README's single test command; .ci/run calls it.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
    echo "error: cargo (Rust toolchain) not found; install it with rustup" >&2
    exit 1
fi
# The plots (plotters) render text through fontconfig and need a font.
if ! fc-list 2>/dev/null | grep -qi dejavu || ! pkg-config --exists fontconfig 2>/dev/null; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        apt-get update -qq && apt-get install -y -qq libfontconfig1-dev fonts-dejavu-core pkg-config >/dev/null
    else
        echo "error: install libfontconfig1-dev, fonts-dejavu-core and pkg-config (apt-get)" >&2
        exit 1
    fi
fi
# The second FMU importer of the tests (the fmi crate, rust-fmi) generates its FMI bindings with
# bindgen at build time, which loads libclang.
if ! compgen -G "/usr/lib/llvm-*/lib/libclang.so" >/dev/null && ! compgen -G "/usr/lib/x86_64-linux-gnu/libclang.so" >/dev/null; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        apt-get update -qq && apt-get install -y -qq libclang-dev >/dev/null
    else
        echo "error: install libclang-dev (apt-get): bindgen needs it to build the fmi crate of the tests" >&2
        exit 1
    fi
fi

# Habits first, so a formatting slip or a lint fails in seconds rather than after the tests:
# one format (rustfmt.toml) and no clippy warning in any target.
if ! cargo fmt --version >/dev/null 2>&1 || ! cargo clippy --version >/dev/null 2>&1; then
    echo "error: rustfmt and clippy are needed (rustup component add rustfmt clippy)" >&2
    exit 1
fi
cargo fmt --all --check
cargo clippy --workspace --all-targets --locked -- -D warnings

# Rust: library, CLI, doc tests, property tests, bad-URDF cases, reference vectors.
cargo test --workspace --locked
# The benchmarks must keep compiling (they are run by hand: cargo bench -p brace-control).
cargo build --locked --benches -p brace-control

# Release: the binaries the Python tests use (the `router` example is the Zenoh router of the ROS 2
# tests), then the tests too slow in a debug build: the case
# studies end to end, the FMU through its C ABI over whole runs of every scenario and method, the
# service's lock-step test over the whole case studies (the debug run above covers 2 s of each).
# All in one --workspace invocation, so that features unify as in the build and nothing (zenoh,
# nalgebra) is compiled twice in release.
cargo build --release --locked --workspace --lib --bins --example bench --example router
cargo test --release --locked --workspace --test case_studies --test c_abi --test lockstep
# A short run of the service's latency benchmark (figures printed, nothing asserted; 60 s runs by
# hand: cargo run --release -p brace-service --example bench -- --duration 60).
"${CARGO_TARGET_DIR:-target}/release/examples/bench" --duration 3 --search-rates 1000,5000 --search-duration 1

# Python: the cross-language tests under tests/ (FMU through fmpy, the service through
# eclipse-zenoh, the MuJoCo and exudyn harness), in the venv that scripts/venv.sh pins.
# They use the release binaries built above.
python=$(./scripts/venv.sh)
# The Python lint (pyflakes, bugbear, import order; settings in ruff.toml) before the tests.
"$python" -m ruff check py-harness tests bench robots/tools
set +e
"$python" -m pytest -q tests
status=$?
set -e
if [ "$status" = 5 ]; then
    echo "error: pytest collected no test" >&2
    exit 1
fi
exit "$status"
