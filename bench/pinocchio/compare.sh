#!/usr/bin/env bash
# Times Pinocchio (C++, from the PyPI wheel's headers and libraries) and `brace bench` on this
# machine in one run, checks that both compute the same Sawyer model, and prints the ratios.
#
# Run by hand from anywhere: bash bench/pinocchio/compare.sh
# It needs PyPI (pip) the first time, so the test suite never runs it.
#
# Environment:
#   ROUNDS=N          interleaved runs of each benchmark (default 7); the table shows medians
#   REBUILD=1         recompile timings.cpp even if the binary is up to date
#   FORCE_PYTHON=1    skip C++ and time Pinocchio from Python (the fallback path)
#   PIN_CXXFLAGS=...  replaces the default optimisation flags (see README.md)
set -euo pipefail
START_NS=$(date +%s%N)
cd "$(dirname "$0")/../.."

PIN_VERSION=4.1.0
URDF=robots/sawyer.urdf
VENV=target/pinocchio-venv
OUT=target/pinocchio-bench
HERE=bench/pinocchio
ROUNDS=${ROUNDS:-7}
CHECK_STATE=5 # the state also checked through `inspect --q --qd --qdd`
mkdir -p "$OUT"

step() { printf '\n== %s\n' "$*"; }
elapsed() { echo "$(( ($(date +%s%N) - START_NS) / 1000000 ))" | awk '{printf "%.1f s", $1 / 1000}'; }

# --- 1. Python venv with the Pinocchio wheel ------------------------------------------------------
step "venv $VENV with pin==$PIN_VERSION"
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
PY="$VENV/bin/python"
installed() { "$PY" -c "import importlib.metadata as m, sys; sys.exit(m.version('$1') != '$2')" 2>/dev/null; }
if ! installed pin "$PIN_VERSION"; then
    "$VENV/bin/pip" install --quiet --disable-pip-version-check "pin==$PIN_VERSION"
fi
# The C++ headers and libraries of Pinocchio come with the wheel's dependency libpinocchio (under
# site-packages/cmeel.prefix). Two header-only dependencies it was built with are not runtime
# requirements of the wheel and are added here: Eigen (cmeel-eigen 3.4.1, the version eigenpy's
# build pins) and urdfdom_headers (cmeel-urdfdom-headers 3.0.0, the version libpinocchio's CMake
# config records).
if ! installed cmeel-eigen 3.4.1 || ! installed cmeel-urdfdom-headers 3.0.0; then
    "$VENV/bin/pip" install --quiet --disable-pip-version-check cmeel-eigen==3.4.1 cmeel-urdfdom-headers==3.0.0
fi
PFX="$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/cmeel.prefix"
"$PY" -c 'import pinocchio; print("pinocchio (python)", pinocchio.__version__)'
echo "prefix $PFX"

# --- 2. Build timings.cpp against the wheel ---------------------------------------------------------
MODE=python
TIMINGS=("$PY" "$HERE/timings.py")
have_headers() {
    for f in include/pinocchio/algorithm/rnea.hpp include/pinocchio/parsers/urdf.hpp include/eigen3/Eigen/Core \
             include/urdfdom_headers/urdf_model/model.h lib/libpinocchio_default.so lib/libpinocchio_parsers.so; do
        [ -e "$PFX/$f" ] || { echo "missing $PFX/$f"; return 1; }
    done
    command -v g++ >/dev/null || { echo "no g++"; return 1; }
}
# Definitions libpinocchio's CMake targets export (pinocchio_headers, pinocchio_parsers).
DEFS=(-DPINOCCHIO_WITH_URDFDOM -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3
      -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0 -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0
      -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30
      -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12)
INCS=(-I"$PFX/include" -I"$PFX/include/eigen3" -I"$PFX/include/urdfdom_headers")
LIBS=(-L"$PFX/lib" -Wl,-rpath,"$PFX/lib" -lpinocchio_parsers -lpinocchio_default -lurdfdom_model)
# -march=native with Eigen kept at the 16-byte alignment and plain malloc the prebuilt libraries
# use (they are built for baseline x86-64): the parser library fills our Model, so both sides must
# agree on Eigen's layout and allocator. The inlining limits are raised because this one
# translation unit holds all of Pinocchio's joint types; with GCC's defaults small Eigen and
# spatial-algebra functions stay out of line and the kernels are 5-20% slower.
NATIVE_FLAGS="-std=c++17 -O3 -DNDEBUG -march=native -DEIGEN_MAX_ALIGN_BYTES=16 -DEIGEN_MALLOC_ALREADY_ALIGNED=1 --param inline-unit-growth=400 --param large-function-growth=400"
PLAIN_FLAGS="-std=c++17 -O3 -DNDEBUG --param inline-unit-growth=400 --param large-function-growth=400"

build() { # build FLAGS: compiles into $OUT/timings, records the flags, smoke-tests the binary
    local flags="$1" t0=$SECONDS timer=()
    [ -x /usr/bin/time ] && timer=(/usr/bin/time -f "compile: %e s wall, %M KB peak memory")
    echo "g++ $flags ... (log: $OUT/compile.log)"
    # shellcheck disable=SC2086
    if "${timer[@]}" g++ $flags "${DEFS[@]}" "${INCS[@]}" "$HERE/timings.cpp" -o "$OUT/timings.new" "${LIBS[@]}" \
           >"$OUT/compile.log" 2>&1 \
       && "$OUT/timings.new" "$URDF" --print-state 0 >/dev/null 2>&1; then
        mv "$OUT/timings.new" "$OUT/timings"
        echo "$flags" >"$OUT/timings.flags"
        [ ${#timer[@]} -gt 0 ] && tail -n 1 "$OUT/compile.log"
        [ ${#timer[@]} -gt 0 ] || echo "compile: $((SECONDS - t0)) s wall"
        echo "compiler warnings (count, kind):"
        grep 'warning:' "$OUT/compile.log" | sed -E 's/^.*warning: //' | sort | uniq -c | cut -c1-160 || echo "  none"
        return 0
    fi
    echo "build or smoke test failed after $((SECONDS - t0)) s:"; tail -n 5 "$OUT/compile.log"
    return 1
}

if [ "${FORCE_PYTHON:-0}" = 1 ]; then
    step "C++ path skipped (FORCE_PYTHON=1)"
elif step "C++ headers in the wheel" && have_headers; then
    echo "found: Pinocchio $(grep -o '"[0-9.]*"' "$PFX/include/pinocchio/config.hpp" | head -n 1), Eigen, urdfdom_headers, libpinocchio_*.so"
    step "build $OUT/timings from $HERE/timings.cpp"
    FLAGS="${PIN_CXXFLAGS:-$NATIVE_FLAGS}"
    if [ "${REBUILD:-0}" != 1 ] && [ -x "$OUT/timings" ] && [ "$OUT/timings" -nt "$HERE/timings.cpp" ] \
       && [ "$(cat "$OUT/timings.flags" 2>/dev/null)" = "$FLAGS" ]; then
        echo "up to date ($FLAGS)"
        MODE=cxx
    elif build "$FLAGS"; then
        MODE=cxx
    elif [ -z "${PIN_CXXFLAGS:-}" ] && echo "retrying without -march=native" && build "$PLAIN_FLAGS"; then
        MODE=cxx
    fi
    if [ "$MODE" = cxx ]; then TIMINGS=("$OUT/timings"); fi
fi
if [ "$MODE" = python ]; then
    echo
    echo "*** The C++ build is not available: Pinocchio is timed from PYTHON (timings.py)."
    echo "*** That baseline is Python-bound: every call pays the bindings' overhead."
fi

# --- 3. brace ---------------------------------------------------------------------------------------
step "cargo build --release -p brace-cli"
cargo build --release -p brace-cli
BRACE=./target/release/brace

# --- 4. Same model: Pinocchio against `brace inspect` -----------------------------------------------
step "check: Pinocchio vs brace inspect (same states; rnea, tip Jacobian, mass matrix to 1e-9)"
"${TIMINGS[@]}" "$URDF" --dump-states "$OUT/states.json"
mapfile -t S < <("${TIMINGS[@]}" "$URDF" --print-state "$CHECK_STATE")
echo "$BRACE inspect --robot $URDF --q ${S[0]} --qd ${S[1]} --qdd ${S[2]} --json"
"$BRACE" inspect --robot "$URDF" --q "${S[0]}" --qd "${S[1]}" --qdd "${S[2]}" --json >"$OUT/inspect-one.json"
"$BRACE" inspect --robot "$URDF" --states "$OUT/states.json" --json >"$OUT/inspect-all.json"
: >"$OUT/check.txt"
"$PY" "$HERE/report.py" flatten "$OUT/inspect-one.json" "$OUT/check.txt" "$CHECK_STATE"
"$PY" "$HERE/report.py" flatten "$OUT/inspect-all.json" "$OUT/check.txt" 0
echo "(state $CHECK_STATE comes first, from the --q/--qd/--qdd call; then all 16 from --states)"
# The check runs before any timing; a mismatch stops the script.
"${TIMINGS[@]}" "$URDF" --check "$OUT/check.txt" --batches 1 >/dev/null

# --- 5. Timings, interleaved ------------------------------------------------------------------------
step "timing: $ROUNDS rounds of brace bench --json and Pinocchio ($MODE), alternating which goes first"
: >"$OUT/brace.jsonl"
: >"$OUT/pinocchio.jsonl"
run_brace() { "$BRACE" bench --json | tee -a "$OUT/brace.jsonl"; }
run_pin() { "${TIMINGS[@]}" "$URDF" 2>/dev/null | tee -a "$OUT/pinocchio.jsonl"; }
for r in $(seq 1 "$ROUNDS"); do
    if [ $((r % 2)) = 1 ]; then run_brace; run_pin; else run_pin; run_brace; fi
done

# --- 6. Table -------------------------------------------------------------------------------------
if [ "$MODE" = cxx ]; then
    step "result: Pinocchio C++, g++ $(cat "$OUT/timings.flags")"
else
    step "result: Pinocchio timed from PYTHON (Python-bound baseline)"
fi
"$PY" "$HERE/report.py" table "$OUT/brace.jsonl" "$OUT/pinocchio.jsonl" "$MODE" "$OUT/results.json" \
    | tee "$OUT/table.txt"
echo
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "figures: $OUT/results.json, $OUT/table.txt"
echo "compare.sh total wall time: $(elapsed)"
