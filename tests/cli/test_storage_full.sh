#!/usr/bin/env bash
# Storage faults, part 2 (issue 9): the disk fills up under a running campaign. The study
# directory is put on a small tmpfs mounted by this test (as root; exit 77, skipped, when it
# cannot be mounted), which is then filled:
#  - while the runs write their periodic checkpoints, filled completely: the campaign stops with
#    exit 75 and a message that says no space is left and in which file; no temporary file is
#    left, each run keeps a checkpoint that verifies, the catalogue passes PRAGMA integrity_check
#    and no run is left "running" or "failed";
#  - while the runs write their run files, a few pages left for the catalogue: the attempt is
#    recorded as interrupted with the message naming run.h5.tmp, the checkpoints stay (the other
#    run, stopped after it, is interrupted too, or done if it found room once the first run's
#    temporary file was removed);
#  - each time, once the space is freed, the same command completes the campaign, bit-identical
#    to an undisturbed one.
# Usage: test_storage_full.sh WETDEM SOURCE_DIR
set -u
WETDEM=$1
SRC=$2
T=$(mktemp -d)
MNT=$T/mnt
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null; done
  mountpoint -q "$MNT" && umount "$MNT"
  rm -rf "$T"
}
trap cleanup EXIT
source "$(dirname "$0")/storage_common.sh"

if [ "$(id -u)" -ne 0 ]; then
  echo "SKIP: mounting a tmpfs to fill needs root (this is uid $(id -u))"
  exit 77
fi
mkdir -p "$MNT"
if ! mount -t tmpfs -o size=32m,mode=0755 wetdem-test-full "$MNT" 2>"$T/mount.err"; then
  echo "SKIP: cannot mount a tmpfs at $MNT: $(cat "$T/mount.err")"
  exit 77
fi
ok "a 32 MB tmpfs at $MNT"

# Fills the tmpfs, leaving $1 bytes.
fill() {
  local leave=${1:-0} avail
  avail=$(df --output=avail -B1 "$MNT" | tail -1)
  if [ "$leave" -eq 0 ]; then
    dd if=/dev/zero of="$MNT/filler" bs=64k status=none 2>/dev/null
  else
    dd if=/dev/zero of="$MNT/filler" bs=4096 count=$(((avail - leave) / 4096)) status=none
  fi
  echo "filled: $(df --output=avail -B1 "$MNT" | tail -1) bytes left"
}
# After a storage fault: nothing half-written, the catalogue sound, no run failed or running,
# the others interrupted (a run that found room for its run file as another's was freed may be
# done), and each unfinished run's newest checkpoint there and verified.
after_fault() {
  local dir=$1 what=$2 tmps n_int
  tmps=$(find "$dir" -name '*.tmp')
  [ -z "$tmps" ] && ok "$what: no temporary file left" || bad "$what: temporary files left: $tmps"
  [ "$(sqlite3 "$dir/catalogue.sqlite" 'PRAGMA integrity_check')" = ok ] && ok "$what: the catalogue passes PRAGMA integrity_check" ||
    bad "$what: integrity_check: $(sqlite3 "$dir/catalogue.sqlite" 'PRAGMA integrity_check')"
  n_int=$(status_count "$dir" interrupted)
  [ "$n_int" -ge 1 ] && [ $((n_int + $(status_count "$dir" done))) -eq $N_RUNS ] &&
    ok "$what: study status: $n_int run(s) interrupted (resumable), the others done, none failed or running" ||
    bad "$what: status: $("$WETDEM" study status "$dir")"
  out=$("$WETDEM" study check "$dir" 2>&1)
  [ $? -eq 0 ] && ok "$what: study check: no drift (every checkpoint verifies)" || bad "$what: study check: $out"
  for r in $RUN_IDS; do
    [ "$(status_of "$dir" "$r")" = done ] || [ -f "$dir/runs/$r/checkpoint.h5" ] || bad "$what: run $r has no checkpoint left"
  done
}

reference_campaign

# --- full while checkpointing ----------------------------------------------------------------------
D=$MNT/a
"$WETDEM" study run "$STUDY" "${SETS[@]}" --dir "$D" --jobs 2 --checkpoint-every 1 --quiet >"$T/a.log" 2>&1 &
mgr=$!
pids+=($mgr)
# Each run stopped (SIGSTOP, tests/cli/proc_common.sh) as soon as the catalogue has its
# checkpoint during shear, the disk filled, and the runs continued once their checkpoint interval
# (1 s) has passed: the next thing each writes is a checkpoint, into a full disk.
campaign_runs() { run_processes "$D" "$mgr"; }
shear_checkpointed() {  # run $1 has a checkpoint during shear; 2: it finished
  [ -f "$D/runs/$1/run.h5" ] && return 2
  log_sheared "$D/runs/$1/log.txt" && [ "$(checkpoint_phase "$D" "$1")" = shear ]
}
stop_at 300 2 campaign_runs shear_checkpointed
case $? in
  0) ;;
  2) bad "precondition missed: run $MISSED finished before it was stopped at a shear checkpoint" ;;
  *) bad "the runs did not reach shear in 300 s" ;;
esac
fill 0
sleep 1.2  # over --checkpoint-every 1 since the checkpoints: each run's next write is its next one
for p in "${STOPPED[@]}"; do kill -CONT "$p"; done
wait $mgr
rc=$?
cat "$T/a.log"
[ $rc -eq 75 ] && ok "disk full while checkpointing: the campaign stopped with exit 75" || bad "exit code $rc"
grep -qE "^wetdem study ci: stopped by a storage fault: .*$D/(runs/[0-9a-f]{16}/checkpoint\.h5\.tmp: .*No space left on device|catalogue\.sqlite: database or disk is full)" "$T/a.log" &&
  ok "its message says no space is left and in which file" || bad "message: $(cat "$T/a.log")"
sqlite3 "$D/catalogue.sqlite" "SELECT run_id, outcome, message FROM attempts"
after_fault "$D" "disk full while checkpointing"
rm "$MNT/filler"
"$WETDEM" study run "$STUDY" "${SETS[@]}" --dir "$D" --jobs 2 --checkpoint-every 1 --quiet >"$T/a2.log" 2>&1 ||
  bad "resume after freeing space: $(tail -3 "$T/a2.log")"
[ "$(grep -l "resuming from .*: shear at" "$D"/runs/*/log.txt | wc -l)" -eq 2 ] && ok "both runs resumed from their shear checkpoints" ||
  bad "resumed: $(grep -h resuming "$D"/runs/*/log.txt)"
same_as_reference "$D" "disk full while checkpointing, space freed, resumed"
rm -rf "$D"

# --- full while writing the run files ----------------------------------------------------------------
D=$MNT/b
# Stopped in shear by SIGTERM (checkpoints written), resumed without periodic checkpoints, and
# the disk filled once both have resumed: the next writes are the run files. Each run is stopped
# (SIGSTOP, tests/cli/proc_common.sh) as soon as its log says its deposition ended, and continued
# once the manager's SIGTERM is pending at it. Resumed, each is stopped as soon as its log says
# so; then the manager is stopped too, so that its catalogue writes (progress every 5 s) cannot
# use up the room left, the disk filled and the runs continued: the next thing written is a run
# file. The manager is continued once both runs have exited.
campaign_runs() { run_processes "$D" "$mgr"; }
shearing() {  # the deposition of run $1 ended; 2: it finished
  [ -f "$D/runs/$1/run.h5" ] && return 2
  log_sheared "$D/runs/$1/log.txt"
}
resumed() {  # run $1 resumed from its checkpoint; 2: it finished
  [ -f "$D/runs/$1/run.h5" ] && return 2
  log_has "$D/runs/$1/log.txt" "wetdem: resuming from"
}
"$WETDEM" study run "$STUDY" "${SETS[@]}" --dir "$D" --jobs 2 --checkpoint-every 1000 --quiet >"$T/b.log" 2>&1 &
mgr=$!
pids+=($mgr)
stop_at 300 2 campaign_runs shearing
case $? in
  0) ;;
  2) bad "precondition missed: run $MISSED finished before it was stopped in shear" ;;
  *) bad "the runs did not reach shear in 300 s" ;;
esac
kill -TERM $mgr
for p in "${STOPPED[@]}"; do continue_when_pending "$p" 15 60 || bad "no SIGTERM passed on to run pid $p in 60 s"; done
wait $mgr
[ $? -eq 130 ] && ok "SIGTERM: both runs stopped with checkpoints" || bad "SIGTERM: $(cat "$T/b.log")"
"$WETDEM" study run "$STUDY" "${SETS[@]}" --dir "$D" --jobs 2 --checkpoint-every 1000 --quiet >"$T/b2.log" 2>&1 &
mgr=$!
pids+=($mgr)
stop_at 120 2 campaign_runs resumed
case $? in
  0) ;;
  2) bad "precondition missed: run $MISSED finished before it was stopped after resuming" ;;
  *) bad "the runs did not resume in 120 s" ;;
esac
kill -STOP $mgr
wait_for 30 is_stopped $mgr || bad "the manager did not stop"
fill $((64 * 1024))  # room for the catalogue's few writes, not for a run file (about 145 kB)
for p in "${STOPPED[@]}"; do kill -CONT "$p"; done
for p in "${STOPPED[@]}"; do wait_for 600 has_exited "$p" || bad "run pid $p did not end in 600 s"; done
kill -CONT $mgr
wait $mgr
rc=$?
cat "$T/b2.log"
[ $rc -eq 75 ] && ok "disk full while writing the run files: exit 75" || bad "exit code $rc"
grep -qE "^wetdem study ci: stopped by a storage fault: run [0-9a-f]{16} stopped: storage: $D/runs/[0-9a-f]{16}/run\.h5\.tmp: .*: No space left on device" "$T/b2.log" &&
  ok "its message says no space is left in run.h5.tmp" || bad "message: $(cat "$T/b2.log")"
n=$(sqlite3 "$D/catalogue.sqlite" "SELECT count(*) FROM attempts WHERE attempt = 2 AND outcome = 'interrupted' AND message LIKE 'storage: %/run.h5.tmp: %No space left on device'")
[ "$n" -ge 1 ] && ok "the attempt recorded as interrupted by the storage fault, with the message naming run.h5.tmp" ||
  bad "attempts: $(sqlite3 "$D/catalogue.sqlite" 'SELECT * FROM attempts')"
grep -q "^wetdem: run [0-9a-f]\{16\}: storage fault: $D/runs/[0-9a-f]\{16\}/run.h5.tmp: .*No space left on device; stopped without writing" "$D"/runs/*/log.txt &&
  ok "the worker's own message names the run and the file" || bad "worker message: $(tail -n 2 "$D"/runs/*/log.txt)"
"$WETDEM" study status "$D" | grep -q "interrupted .*storage: .*No space left on device" && ok "study status shows the storage fault" ||
  bad "status: $("$WETDEM" study status "$D")"
after_fault "$D" "disk full while writing the run files"
rm "$MNT/filler"
"$WETDEM" study run "$STUDY" "${SETS[@]}" --dir "$D" --jobs 2 --checkpoint-every 1000 --quiet >"$T/b3.log" 2>&1 ||
  bad "resume after freeing space: $(tail -3 "$T/b3.log")"
same_as_reference "$D" "disk full while writing run files, space freed, resumed"

no_hdf5_stacks "$T"/*.log "$MNT"/*/runs/*/log.txt
finish
