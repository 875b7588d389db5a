#!/usr/bin/env bash
# The defaults stay within the errors bench/README.md states (issue 7): runs
# `wetdem bench accuracy configs/accuracy/demo.toml` (about 25 minutes on 2 cores; label long,
# not in CI) and checks that the variant with the shipped defaults (the time step at the stability
# bound, every other knob at its default) has a score <= 1: each of its errors (stationary A/A0,
# band phi, band centre and width) within the tolerance of the file, which bench/README.md quotes.
# Usage: test_accuracy_defaults.sh WETDEM SOURCE_DIR [OUT]  (OUT: keep the runs there, resumable)
set -u
WETDEM=$1
SRC=$2
OUT=${3:-$(mktemp -d)/accuracy}
"$WETDEM" bench accuracy "$SRC/configs/accuracy/demo.toml" -o "$OUT" || { echo "FAIL: bench accuracy"; exit 1; }
row=$(grep '^"time step","2.32e-06"' "$OUT/accuracy.csv")
[ -n "$row" ] || { echo "FAIL: no row for the default time step in $OUT/accuracy.csv"; exit 1; }
# The score is the column so named (the labels of the time-step rows have no commas).
sc=$(head -1 "$OUT/accuracy.csv" | tr ',' '\n' | grep -n -x score | cut -d: -f1)
score=$(echo "$row" | awk -F, -v c="$sc" '{ print $c }')
echo "defaults (dt at the bound): score $score (errors in units of the tolerances)"
awk -v s="$score" 'BEGIN { exit !(s <= 1) }' && { echo "ok: within the stated tolerances"; exit 0; }
echo "FAIL: the defaults' errors exceed the tolerances: $row"
exit 1
