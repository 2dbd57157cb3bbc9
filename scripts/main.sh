#!/usr/bin/env bash
# The main job: build brace in release mode and compare every controller on both case studies and
# on the heavy lift with a payload body
# (tables on stdout; comparison.json, per-method timeseries and the paper's plots under out/).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! fc-list 2>/dev/null | grep -qi dejavu || ! pkg-config --exists fontconfig 2>/dev/null; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        apt-get update -qq && apt-get install -y -qq libfontconfig1-dev fonts-dejavu-core pkg-config >/dev/null
    fi
fi
cargo build --release --locked -p brace-cli
for scenario in blasting-b blasting-a heavy-lift heavy-lift-payload; do
    ./target/release/brace compare "robots/scenarios/$scenario.toml" --out "out/$scenario"
    echo
done
