#!/usr/bin/env bash
# The main job: build brace in release mode and compare every controller on both case studies and
# on the heavy lift with a payload body, with real actuators and with the paper's 60 N on those
# actuators (tables on stdout; comparison.json, per-method timeseries and the paper's plots under
# out/), then blasting-b through the FMU and the Zenoh service on MuJoCo and exudyn plants, and
# both real-actuator heavy lifts through the FMU on the high-fidelity MuJoCo Sawyer (out/harness/).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! fc-list 2>/dev/null | grep -qi dejavu || ! pkg-config --exists fontconfig 2>/dev/null; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        apt-get update -qq && apt-get install -y -qq libfontconfig1-dev fonts-dejavu-core pkg-config >/dev/null
    fi
fi
target=${CARGO_TARGET_DIR:-target}
cargo build --release --locked -p brace-cli
for scenario in blasting-b blasting-a heavy-lift heavy-lift-payload heavy-lift-real heavy-lift-overload; do
    "$target/release/brace" compare "robots/scenarios/$scenario.toml" --out "out/$scenario"
    echo
done

# The whole system: blasting-b through the FMU (FMI 2.0; and FMI 3.0 on MuJoCo) on MuJoCo and exudyn and through the Zenoh service
# (lock-step) on MuJoCo, against the built-in run, one table (py-harness, docs/harness.md).
cargo build --release --locked --workspace
python=$(./scripts/venv.sh)
"$python" -m brace_harness compare robots/scenarios/blasting-b.toml --out out/harness/blasting-b \
    --methods mke-damped,proposed --runs fmu:mujoco,fmu3:mujoco,fmu:exudyn,zenoh:mujoco --start-service --brace-bin "$target/release"
for scenario in heavy-lift-real heavy-lift-overload; do
    echo
    "$python" -m brace_harness compare "robots/scenarios/$scenario.toml" --out "out/harness/$scenario" \
        --methods mke-damped,proposed,proposed-descent --runs fmu:mujoco-real,fmu:exudyn --brace-bin "$target/release"
done
