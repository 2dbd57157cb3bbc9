#!/usr/bin/env bash
# Benchmark of the Python harness: wall time per simulated second for each coupling x plant at the
# scenario's 1 kHz control rate (split into plant, shell and Python glue), then the free-running
# Zenoh coupling for 60 s of wall clock (missed periods, latency percentiles). One run, one machine.
#   ./scripts/bench-harness.sh [SCENARIO] [extra options of python -m brace_harness.bench]
set -euo pipefail
cd "$(dirname "$0")/.."
scenario=${1:-robots/scenarios/blasting-b.toml}
shift || true
cargo build --release --locked --workspace
python=$(./scripts/venv.sh)
target=${CARGO_TARGET_DIR:-target}
echo "machine: $(nproc) cores, $(uptime)"
"$python" -m brace_harness.bench "$scenario" --brace-bin "$target/release" "$@"
echo "after: $(uptime)"
