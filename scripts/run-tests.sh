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
# --timeout: the fail-safe of tests without their own (tests/CMakeLists.txt says why it is generous)
ctest --test-dir build -LE long --output-on-failure -j"$(nproc)" --timeout 1800
# Checked builds: the scene and study readers, and runs of what they accept, fuzzed for a minute
# (three targets, 20 s each; clang, libFuzzer, ASan, UBSan; build-fuzz/). The unit and regression
# tests under ASan and UBSan (scripts/run-sanitizers.sh, build-asan/) add about 8 minutes on 2
# cores, which would take CI past its 20-minute budget: they run when WETDEM_SANITIZE=1 is set,
# and before every merge of engine or storage changes.
bash scripts/run-fuzz.sh 20
if [[ ${WETDEM_SANITIZE:-0} == 1 ]]; then bash scripts/run-sanitizers.sh; fi
