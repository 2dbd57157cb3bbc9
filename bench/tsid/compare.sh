#!/usr/bin/env bash
# TSID (Stack-of-Tasks `tsid` from PyPI: task-space inverse dynamics, one QP per control step) on
# Brace's heavy-lift scenarios, next to Brace's four methods, in one run: tracking, torques, time
# at the force ranges and on the joint stops, and the step times (TSID's QP step and Brace's
# runtime step, each measured here). Prints a table; writes target/tsid-bench/results.json.
#
# Run by hand from anywhere: bash bench/tsid/compare.sh
# It needs PyPI the first time (and builds libtsid from source then, ~11 min), so the test suite
# never runs it.
#
# Environment:
#   REPEATS=N     closed-loop repetitions for the step times, each step its fastest (default 9,
#                 as `brace bench --scenario`)
#   OWN_PLANT=0   skip TSID on bench/tsid's own MuJoCo plant (default 1: run it too)
#   HARNESS=0     skip py-harness (Brace via FMU and TSID on the harness's mujoco-real plant)
#   FORCE60="0 0 60"  the wrench of the 60 N case when robots/scenarios/heavy-lift-overload.toml
#                 is missing (then heavy-lift-real.toml with this force is used)
set -euo pipefail
START_NS=$(date +%s%N)
cd "$(dirname "$0")/../.."

VENV=target/tsid-venv
OUT=target/tsid-bench
HERE=bench/tsid
REPEATS=${REPEATS:-9}
OWN_PLANT=${OWN_PLANT:-1}
HARNESS=${HARNESS:-1}
METHODS=(mke mke-damped proposed proposed-descent)

step() { printf '\n== %s\n' "$*"; }
elapsed() { echo "$(( ($(date +%s%N) - START_NS) / 1000000 ))" | awk '{printf "%.1f s", $1 / 1000}'; }

# --- 1. venv with tsid, Pinocchio 4.0.0 and MuJoCo -------------------------------------------------
step "venv $VENV (bench/tsid/constraints.txt)"
mkdir -p "$OUT"
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
PY="$VENV/bin/python"
installed() { "$PY" -c "import importlib.metadata as m, sys; sys.exit(m.version('$1') != '$2')" 2>/dev/null; }
if ! installed tsid 1.10.0 || ! installed libtsid 1.10.0 || ! installed pin 4.0.0 || ! installed libpinocchio 4.0.0 \
   || ! installed mujoco 4.1.0 || ! installed numpy 2.4.6; then
    # PIP_CONSTRAINT reaches the isolated build of libtsid (an sdist) too: it must be built
    # against libpinocchio 4.0.0, the Pinocchio the tsid wheel was compiled with.
    t0=$SECONDS
    PIP_CONSTRAINT="$PWD/$HERE/constraints.txt" "$VENV/bin/pip" install --disable-pip-version-check --progress-bar off \
        -c "$HERE/constraints.txt" tsid==1.10.0 mujoco==4.1.0 numpy==2.4.6 >"$OUT/pip.log" 2>&1 \
        || { tail -n 30 "$OUT/pip.log"; exit 1; }
    echo "pip install: $((SECONDS - t0)) s (log: $OUT/pip.log)"
fi
"$PY" - <<'EOF' 2>&1 | grep -v "to-Python converter"
import importlib.metadata as m
import numpy as np, pinocchio as pin, tsid
robot = tsid.RobotWrapper(pin.buildModelFromUrdf("robots/sawyer.urdf"), tsid.FIXED_BASE_SYSTEM, False)
assert robot.na == 7, robot.na
print("tsid", m.version("tsid"), "libtsid", m.version("libtsid"), "pin", pin.__version__, "libpinocchio", m.version("libpinocchio"),
      "mujoco", m.version("mujoco"), "numpy", np.__version__, "- RobotWrapper OK")
EOF

# --- 2. brace ---------------------------------------------------------------------------------------
step "cargo build --release -p brace-cli -p brace-fmu-export"
cargo build --release -p brace-cli -p brace-fmu-export
# Copies: others may rebuild target/release while this runs; every brace figure comes from one
# build. `brace fmu` packs the libbrace_fmu.so next to the binary.
mkdir -p "$OUT/bin"
cp target/release/brace target/release/libbrace_fmu.so "$OUT/bin/"
BRACE="$OUT/bin/brace"
echo "brace binary: $BRACE ($(sha256sum "$BRACE" | cut -c1-16)), libbrace_fmu.so ($(sha256sum "$OUT/bin/libbrace_fmu.so" | cut -c1-16))"

# --- 3. the harness -----------------------------------------------------------------------------------
HPY=""
if [ "$HARNESS" = 1 ]; then
    step "project venv (./scripts/venv.sh) for py-harness"
    HPY=$(./scripts/venv.sh)
    if ! "$HPY" -c 'import sys; from brace_harness.plants.factory import KINDS; sys.exit("mujoco-real" not in KINDS)' 2>/dev/null; then
        echo "py-harness has no mujoco-real plant: Brace runs on the built-in plant only, TSID on bench/tsid's own plant"
        HPY=""
    fi
fi

# --- 4. scenarios, every control step recorded -------------------------------------------------------
step "scenarios"
rm -rf "$OUT/scenarios" "$OUT/tsid" "$OUT/brace-builtin" "$OUT/brace-mujoco-real" "$OUT/brace-bench"
mkdir -p "$OUT/scenarios"
"$PY" "$HERE/report.py" variant robots/scenarios/heavy-lift-real.toml "$OUT/scenarios/heavy-lift-real.toml"
SCENARIOS=(heavy-lift-real)
if [ -f robots/scenarios/heavy-lift-overload.toml ]; then
    "$PY" "$HERE/report.py" variant robots/scenarios/heavy-lift-overload.toml "$OUT/scenarios/heavy-lift-overload.toml"
    SCENARIOS+=(heavy-lift-overload)
else
    read -r -a F60 <<<"${FORCE60:-0 0 60}"
    echo "robots/scenarios/heavy-lift-overload.toml is missing: heavy-lift-real with force ${F60[*]} N instead"
    "$PY" "$HERE/report.py" variant robots/scenarios/heavy-lift-real.toml "$OUT/scenarios/heavy-lift-real-60N.toml" \
        --force "${F60[@]}" --name-suffix -60N
    SCENARIOS+=(heavy-lift-real-60N)
fi
for s in "${SCENARIOS[@]}"; do echo "$OUT/scenarios/$s.toml (record_rate = control_rate)"; done

# --- 5. runs ---------------------------------------------------------------------------------------
for s in "${SCENARIOS[@]}"; do
    SCEN="$OUT/scenarios/$s.toml"
    step "$s: brace simulate (built-in plant), ${METHODS[*]}"
    for m in "${METHODS[@]}"; do
        "$BRACE" simulate "$SCEN" --method "$m" --out "$OUT/brace-builtin/$s/$m" --no-plots | sed -n 3p
    done
    if [ -n "$HPY" ]; then
        step "$s: brace via FMU on py-harness mujoco-real"
        mkdir -p "$OUT/brace-mujoco-real/$s"
        for m in "${METHODS[@]}"; do
            log="$OUT/brace-mujoco-real/$s/$m.log"
            "$HPY" -m brace_harness run "$SCEN" --via fmu --plant mujoco-real --method "$m" \
                --out "$OUT/brace-mujoco-real/$s/$m" --brace-bin "$OUT/bin" --no-plots >"$log" 2>&1 || { cat "$log"; exit 1; }
            grep -E "^$m |^wall" "$log" || cat "$log"
        done
    fi
    step "$s: timing, brace bench --scenario (each step the fastest of 9 runs) and TSID ($REPEATS runs)"
    mkdir -p "$OUT/brace-bench"
    "$BRACE" bench --scenario "$SCEN" --json >"$OUT/brace-bench/$s.json"
    START="$OUT/brace-builtin/$s/mke/timeseries.csv"
    tsid_run() { # tsid_run DIR ARGS...: one run_tsid.py run into $OUT/tsid/$s/DIR
        local dir=$1
        shift
        "$PY" "$HERE/run_tsid.py" "$SCEN" --start-csv "$START" --repeats "$REPEATS" --out "$OUT/tsid/$s/$dir" "$@" 2>&1 \
            | grep -v "to-Python converter"
    }
    if [ -n "$HPY" ]; then
        PYTHONPATH=py-harness/src tsid_run mujoco-real --plant mujoco-real --brace "$BRACE"
        # The same without TSID's joint bounds: what a stop does to a TSID that knows none.
        PYTHONPATH=py-harness/src tsid_run mujoco-real-no-joint-bounds --plant mujoco-real --brace "$BRACE" \
            --no-joint-bounds --label "tsid, no joint bounds"
    fi
    if [ "$OWN_PLANT" = 1 ] || [ -z "$HPY" ]; then
        tsid_run own-mujoco --plant own
    fi
done

# --- 6. table -----------------------------------------------------------------------------------------
step "result"
"$PY" "$HERE/report.py" table "$OUT"
echo
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "figures: $OUT/results.json, $OUT/table.txt"
echo "compare.sh total wall time: $(elapsed)"
