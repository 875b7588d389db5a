#!/usr/bin/env bash
# Installs what is missing, builds (warnings as errors) and runs the test suite, then the checked
# builds (scripts/run-fuzz.sh, scripts/run-sanitizers.sh). Long validation
# runs carry the ctest label "long" and are skipped here; run them with: ctest --test-dir build -L long
# The Slurm backend's test (label "slurm", tests/cli/test_slurm.sh) runs here: it installs munge and
# Slurm if missing, runs a single-node cluster as root for its duration, and is reported as skipped,
# saying why, where it cannot.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DWETDEM_WERROR=ON
cmake --build build -j"$(nproc)"
ctest --test-dir build -LE long --output-on-failure -j"$(nproc)" --timeout 600
# Checked builds: the scene and study readers fuzzed for a minute (clang, libFuzzer, ASan, UBSan;
# build-fuzz/), then the unit and regression tests built with ASan and UBSan (build-asan/).
bash scripts/run-fuzz.sh 30
bash scripts/run-sanitizers.sh
