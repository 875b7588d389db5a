#!/usr/bin/env bash
# Builds wetdem and its tests with AddressSanitizer and UndefinedBehaviorSanitizer into
# build-asan/ and runs the unit and regression tests there. Any report fails the test it is in.
# Usage: bash scripts/run-sanitizers.sh     (WETDEM_BUILD_JOBS sets the parallelism; default nproc)
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${WETDEM_BUILD_JOBS:-$(nproc)}

start=$(date +%s)
# -O1 and line tables only: half the compile time of -O2 -g, and reports still name file:line.
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DWETDEM_SANITIZE=ON -DWETDEM_BENCH=OFF >/dev/null
# Only what the two labels run.
cmake --build build-asan -j"$jobs" --target wetdem_unit_tests wetdem_regression_tests
built=$(date +%s)
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --test-dir build-asan -L "unit|regression" --output-on-failure -j"$jobs" --timeout 900
echo "run-sanitizers: unit and regression tests pass under ASan and UBSan (build $((built - start)) s, total $(($(date +%s) - start)) s)"
