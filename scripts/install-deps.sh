#!/usr/bin/env bash
# Installs the Debian packages wetdem needs, only those that are missing. Idempotent; run as root.
set -euo pipefail
pkgs=(
  build-essential cmake pkg-config git
  libeigen3-dev            # Eigen: set-up, analysis, fits
  libhdf5-dev hdf5-tools   # HDF5 with the C++ API (run files)
  libsqlite3-dev sqlite3   # study catalogue
  libgsl-dev               # root finding, ODEs, fits
  libtomlplusplus-dev      # scene and study files
  libcli11-dev             # command line
  libfmt-dev               # formatting
  libgtest-dev libgmock-dev  # tests
  libbenchmark-dev         # bench/
  librsvg2-bin             # rsvg-convert: the report's figures as PNG (wetdem study report)
  chromium                 # headless rendering of the report in its test (tests/cli/test_report.sh)
  clang libclang-rt-dev libomp-dev  # libFuzzer targets of the readers (scripts/run-fuzz.sh)
)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "install-deps: installing ${missing[*]}"
  if [[ $(id -u) -ne 0 ]]; then echo "install-deps: run as root (missing: ${missing[*]})" >&2; exit 1; fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "install-deps: all packages present"
fi
