# Shared by tests/cli/test_storage_*.sh (sourced): the study they run, the reference campaign,
# comparisons bit for bit, and checks of the output.
# Expects WETDEM, SRC and T (a scratch directory) to be set.

# Two runs of the CI study (configs/studies/ci.toml: 0.1 s of deposition, 0.05 s of shear, about
# 15 s each on one core): dry and cohesive at V = 0.16 m/s.
STUDY=$SRC/configs/studies/ci.toml
SETS=(--set 'sweep.v_shear=[0.16]')
N_RUNS=2

fails=0
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }
finish() {
  echo "$(basename "$0" .sh): $fails failed"
  [ $fails -eq 0 ]
}

# The numbers a run produced, without timings: series, surface profiles, fields, stationarity
# record and snapshots, as CSV with 17 significant digits (as tests/cli/test_study.sh).
fingerprint() {
  local h5=$1
  for d in $("$WETDEM" export "$h5" | grep -E '^/(series|surface|fields|stationarity|snapshots)'); do
    echo "$d"
    "$WETDEM" export "$h5" "$d"
  done
}
# The results CSV without the columns that depend on the machine: its speed, and the host of a
# run's last attempt (a run resumed on another machine records that one).
physics_results() {
  "$WETDEM" study results "$1" |
    awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) keep[i] = ($i !~ /wall_seconds|particle_steps_per_second|^host$/) }
             { line = ""; for (i = 1; i <= NF; i++) if (keep[i]) line = line $i ","; print line }'
}
status_count() {  # how many runs of `study status DIR` are in state $2
  "$WETDEM" study status "$1" | awk -v s="$2" '$6 == s' | wc -l
}
status_of() {  # the state `study status DIR` shows for run $2
  "$WETDEM" study status "$1" | awk -v r="$2" '$1 == r { print $6 }'
}
# wait_for, stop_at (a run SIGSTOPped at the moment a test needs), run_processes, ...
source "$(dirname "${BASH_SOURCE[0]}")/proc_common.sh"
# The checkpoint phase the catalogue of study directory $1 records for run $2 (empty: none).
checkpoint_phase() {
  sqlite3 -cmd '.timeout 10000' "$1/catalogue.sqlite" "SELECT coalesce(checkpoint_phase, '') FROM runs WHERE id = '$2'" 2>/dev/null
}

# The undisturbed campaign every disturbed one is compared with: $T/ref.
reference_campaign() {
  "$WETDEM" study run "$STUDY" "${SETS[@]}" --dir "$T/ref" --jobs 2 --quiet >"$T/ref.log" 2>&1 ||
    bad "reference campaign: $(tail -3 "$T/ref.log")"
  [ "$(status_count "$T/ref" done)" -eq $N_RUNS ] && ok "reference campaign: $N_RUNS runs done" ||
    bad "reference campaign: $("$WETDEM" study status "$T/ref")"
  RUN_IDS=$(ls "$T/ref/runs")
}

# Every run of study directory $1 done, its run file bit-identical to the reference's, and the
# scalar results the same.
same_as_reference() {
  local dir=$1 what=$2 same=1
  [ "$(status_count "$dir" done)" -eq $N_RUNS ] || { bad "$what: not all done: $("$WETDEM" study status "$dir")"; return; }
  for r in $RUN_IDS; do
    cmp -s <(fingerprint "$T/ref/runs/$r/run.h5") <(fingerprint "$dir/runs/$r/run.h5") ||
      { same=0; bad "$what: run $r differs from the undisturbed campaign"; }
  done
  cmp -s <(physics_results "$T/ref") <(physics_results "$dir") ||
    { same=0; bad "$what: results differ: $(diff <(physics_results "$T/ref") <(physics_results "$dir"))"; }
  [ $same -eq 1 ] && ok "$what: every run done, run files and results bit-identical to the undisturbed campaign"
}

# No HDF5 error stack reached any output: HDF5's diagnostics are turned into one-line messages.
no_hdf5_stacks() {
  if grep -rlE 'HDF5-DIAG|^ *#[0-9]{3}: |infinite loop closing library|H5Dclose failed' "$@" 2>/dev/null | grep -q .; then
    bad "an HDF5 error stack was printed: $(grep -rlE 'HDF5-DIAG|#[0-9]{3}: |infinite loop|H5Dclose failed' "$@" | head -3)"
  else
    ok "no HDF5 error stack in any output"
  fi
}

# Flips bytes at the middle of file $1 (a value changed on disk behind HDF5's back).
damage() {
  local f=$1 size
  size=$(stat -c %s "$f")
  printf '\xde\xad\xbe\xef' | dd of="$f" bs=1 seek=$((size / 2)) conv=notrunc status=none
}
