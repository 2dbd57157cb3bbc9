#!/usr/bin/env bash
# The main job: build brace in release mode and inspect the Sawyer at its neutral pose.
# (Becomes the case-study comparison once the controllers land.)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p brace-cli
./target/release/brace inspect --robot robots/sawyer.urdf --tip right_hand \
    --q 0,-1.18,0,2.18,0,0.57,3.3161 --qd 0.2,0.2,0.2,0.2,0.2,0.2,0.2 --qdd 0.5,0.5,0.5,0.5,0.5,0.5,0.5
./target/release/brace bench
