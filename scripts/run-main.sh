#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job: the demo study
# (configs/studies/demo.toml: the dry bed, two gammas and an equal-Bond partner at the fast shear,
# 4 runs on the reference cell, sized for under 30 minutes on 2 cores) with the study manager,
# then its report. Interrupted, the same command resumes where it stopped; a second call finds
# every run done and only rewrites the report.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)" --target wetdem
dir=out/demo
./build/wetdem study plan configs/studies/demo.toml --dir "$dir"
./build/wetdem study run configs/studies/demo.toml --dir "$dir" --checkpoint-every 60
./build/wetdem study status "$dir"
./build/wetdem study results "$dir" >"$dir/results.csv"
./build/wetdem study report "$dir"
echo "results: $dir/results.csv"
echo "report: $(pwd)/$dir/report/report.html"
