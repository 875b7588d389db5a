#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz/) with clang, ASan and UBSan into build-fuzz/, then runs
# each for a bounded time, starting from the shipped configs and tests/fuzz/seeds/: fuzz_scene and
# fuzz_study on the scene and study readers, fuzz_run on what the scene reader accepts (run and
# benchmarked for a few steps), fuzz_study also starting a study's first run. Fails on any crash,
# hang (an input taking over 10 s), leak, sanitizer report, badly formed InputError or accepted
# scene that does not run; the input that caused it is left in build-fuzz/artifacts/.
# Usage: bash scripts/run-fuzz.sh [SECONDS_PER_TARGET]   (default 30; CI runs 20 each, a minute in all)
# WETDEM_BUILD_JOBS sets the build's parallelism (default: nproc).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-30}
jobs=${WETDEM_BUILD_JOBS:-$(nproc)}

start=$(date +%s)
cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang \
  -DCMAKE_CXX_COMPILER=clang++ -DWETDEM_FUZZ=ON -DWETDEM_TESTS=OFF -DWETDEM_BENCH=OFF >/dev/null
cmake --build build-fuzz -j"$jobs" --target fuzz_scene fuzz_study fuzz_run
built=$(date +%s)

# libFuzzer reads seed directories (not files) and adds what it finds to the first one.
rm -rf build-fuzz/seeds build-fuzz/artifacts
mkdir -p build-fuzz/seeds/{scene,study,run} build-fuzz/corpus/{scene,study,run} build-fuzz/artifacts
cp configs/*.toml tests/fuzz/seeds/scene/*.toml build-fuzz/seeds/scene/
cp configs/studies/*.toml tests/fuzz/seeds/study/*.toml build-fuzz/seeds/study/
cp configs/*.toml tests/fuzz/seeds/scene/*.toml tests/fuzz/seeds/run/*.toml build-fuzz/seeds/run/

export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
for target in scene study run; do
  echo "run-fuzz: fuzz_$target for ${seconds} s"
  build-fuzz/tests/fuzz/fuzz_$target build-fuzz/corpus/$target build-fuzz/seeds/$target \
    -dict=tests/fuzz/toml.dict -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -max_len=16384 -artifact_prefix=build-fuzz/artifacts/$target- -print_final_stats=1 \
    2>build-fuzz/fuzz_$target.log || {
    tail -n 60 build-fuzz/fuzz_$target.log
    echo "run-fuzz: fuzz_$target FAILED; the input is in build-fuzz/artifacts/" >&2
    exit 1
  }
  grep -E '^stat::number_of_executed_units|^stat::peak_rss_mb' build-fuzz/fuzz_$target.log |
    sed "s/^/run-fuzz: fuzz_$target /"
done
echo "run-fuzz: no crash, hang or sanitizer report (build $((built - start)) s, total $(($(date +%s) - start)) s)"
