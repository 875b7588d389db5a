#!/usr/bin/env bash
# Storage faults, part 1 (issue 9): run files and checkpoints damaged on disk, and `study check`.
#  - a clean study checks clean (exit 0, info lines only); misuse is exit 2;
#  - done runs whose run.h5 has bytes changed or is truncated are found by `study check` (exit 1,
#    one line each naming the run and saying what is wrong) and by the report; --repair sets the
#    files aside and puts the runs back to pending; `study run` runs them again, bit-identically;
#  - other drift: an edited scene.toml, a done run holding another run's file, a complete run.h5
#    of a run not done (adopted by --repair), an unknown run directory, a leftover temporary file,
#    a catalogue whose header is destroyed;
#  - a campaign killed with SIGKILL (both runs with two checkpoints) whose checkpoints are then
#    damaged: one run falls back to checkpoint.prev.h5, the other, with both damaged, restarts;
#    the catalogue and `study status` say which; the results are bit-identical to an undisturbed
#    campaign;
#  - no HDF5 error stack is printed anywhere.
# Usage: test_storage_files.sh WETDEM SOURCE_DIR
set -u
WETDEM=$1
SRC=$2
T=$(mktemp -d)
pids=()
trap 'for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null; done; rm -rf "$T"' EXIT
source "$(dirname "$0")/storage_common.sh"

# --- a clean study, and misuse ------------------------------------------------------------------
reference_campaign
A=$(echo $RUN_IDS | cut -d' ' -f1)
B=$(echo $RUN_IDS | cut -d' ' -f2)
out=$("$WETDEM" study check "$T/ref" 2>&1)
rc=$?
[ $rc -eq 0 ] && ! grep -q '^drift' <<<"$out" && grep -qx "study check $T/ref: 2 run(s), 0 problem(s)" <<<"$out" &&
  grep -qx "info: 2 lock file(s) held by no process: left by runs that ended or were killed (harmless: a lock is an flock, not the file)" <<<"$out" &&
  ok "study check of a clean study: exit 0, the free lock files as info" || bad "clean check: rc $rc: $out"
out=$("$WETDEM" study check "$T/nothing" 2>&1)
rc=$?
[ $rc -eq 2 ] && [ "$out" = "wetdem: $T/nothing: no study catalogue (catalogue.sqlite) here" ] &&
  ok "study check of a directory that is not a study: exit 2: $out" || bad "check misuse: rc $rc: $out"
"$WETDEM" study check >/dev/null 2>&1
[ $? -eq 2 ] && ok "study check without a directory: exit 2" || bad "study check without a directory"

# --- done runs whose run files were damaged on disk ---------------------------------------------
cp -a "$T/ref" "$T/c"
damage "$T/c/runs/$A/run.h5"
size_b=$(stat -c %s "$T/c/runs/$B/run.h5")
truncate -s 60000 "$T/c/runs/$B/run.h5"
echo "# edited by hand" >>"$T/c/runs/$A/scene.toml"
mkdir "$T/c/runs/0123456789abcdef"
touch "$T/c/runs/$B/checkpoint.h5.tmp"
out=$("$WETDEM" study check "$T/c" 2>&1)
rc=$?
echo "$out"
[ $rc -eq 1 ] && ok "study check with drift: exit 1" || bad "check of damaged files: rc $rc"
grep -qE "^drift: run $A: done, but $T/c/runs/$A/run.h5: damaged: its bytes do not match the checksum written with them \(fnv1a64 [0-9a-f]{16}, written [0-9a-f]{16}\)$" <<<"$out" &&
  ok "a run.h5 with bytes changed: found, with the run id" || bad "damaged run.h5 not reported"
grep -qx "drift: run $B: done, but $T/c/runs/$B/run.h5: truncated: 60000 of the $size_b bytes written" <<<"$out" &&
  ok "a truncated run.h5: found, with the run id and the sizes" || bad "truncated run.h5 not reported"
grep -qx "drift: run $A: $T/c/runs/$A/scene.toml is not the catalogue's scene (edited?): the run would fail its run id check" <<<"$out" &&
  ok "an edited scene.toml: found" || bad "edited scene.toml not reported"
grep -qx "drift: $T/c/runs/0123456789abcdef: not a run of the catalogue" <<<"$out" &&
  ok "an unknown run directory: found" || bad "unknown run directory not reported"
grep -qx "info: run $B: $T/c/runs/$B/checkpoint.h5.tmp: left by a write that was cut short (harmless: replaced by the next one)" <<<"$out" &&
  ok "a leftover temporary file: info" || bad "leftover temporary not reported"
[ "$(grep -c '^drift' <<<"$out")" -eq 4 ] && grep -qx "study check $T/c: 2 run(s), 4 problem(s) (--repair mends what it can)" <<<"$out" &&
  ok "one line per problem, 4 problems" || bad "drift lines: $(grep -c '^drift' <<<"$out")"
# Reading the results (the report) finds them too.
"$WETDEM" study report "$T/c" --out "$T/c_report/report.html" >"$T/report.out" 2>&1 || bad "report: $(cat "$T/report.out")"
grep -q "run $A: $T/c/runs/$A/run.h5: damaged: its bytes do not match" "$T/c_report/report.html" &&
  grep -q "run $B: $T/c/runs/$B/run.h5: truncated: 60000 of the $size_b bytes written" "$T/c_report/report.html" &&
  ok "the report lists both damaged run files as missing data, with the run ids" || bad "report: $(grep -c damaged "$T/c_report/report.html")"

out=$("$WETDEM" study check "$T/c" --repair 2>&1)
rc=$?
echo "$out" | grep '^repaired'
[ $rc -eq 1 ] &&
  grep -qx "repaired: run $A: marked pending, its results removed from the catalogue; run.h5 renamed to $T/c/runs/$A/run.h5.damaged: \`study run\` runs it again" <<<"$out" &&
  grep -qx "repaired: run $B: marked pending, its results removed from the catalogue; run.h5 renamed to $T/c/runs/$B/run.h5.damaged: \`study run\` runs it again" <<<"$out" &&
  grep -qx "repaired: run $A: wrote $T/c/runs/$A/scene.toml from the catalogue (the edited one kept as $T/c/runs/$A/scene.toml.edited)" <<<"$out" &&
  ok "--repair: broken done runs back to pending, files set aside, scene.toml rewritten (exit 1: drift was found)" ||
  bad "--repair: rc $rc: $out"
[ -f "$T/c/runs/$A/run.h5.damaged" ] && [ ! -e "$T/c/runs/$A/run.h5" ] && [ -f "$T/c/runs/$A/scene.toml.edited" ] &&
  [ -d "$T/c/runs/0123456789abcdef" ] && ok "--repair deleted nothing" || bad "after --repair: $(ls "$T/c/runs/$A")"
[ "$(status_of "$T/c" "$A")" = pending ] && [ "$(status_of "$T/c" "$B")" = pending ] &&
  "$WETDEM" study status "$T/c" | grep "^$A" | grep -q "reset by study check: $T/c/runs/$A/run.h5: damaged" &&
  ok "study status: both pending, with the reason" || bad "status after repair: $("$WETDEM" study status "$T/c")"
[ "$(sqlite3 "$T/c/catalogue.sqlite" "SELECT count(*) FROM results")" -eq 0 ] && ok "their results are out of the catalogue" ||
  bad "results left: $(sqlite3 "$T/c/catalogue.sqlite" "SELECT count(*) FROM results")"
rmdir "$T/c/runs/0123456789abcdef"
out=$("$WETDEM" study check "$T/c" 2>&1)
[ $? -eq 0 ] && ok "after --repair (and the unknown directory removed by hand) the study checks clean" || bad "check after repair: $out"
"$WETDEM" study run "$STUDY" "${SETS[@]}" --dir "$T/c" --jobs 2 --quiet >"$T/c.log" 2>&1 || bad "re-run: $(tail -3 "$T/c.log")"
same_as_reference "$T/c" "damaged run files repaired and run again"
[ "$("$WETDEM" study status "$T/c" | awk -v a="$A" '$1 == a { print $10 }')" -eq 2 ] && ok "the repaired run was run once more (2 attempts)" || bad "attempts"

# --- more drift: another run's file, a complete run file of a run not done ---------------------
cp -a "$T/ref" "$T/d"
cp "$T/d/runs/$B/run.h5" "$T/d/runs/$A/run.h5"
sqlite3 "$T/d/catalogue.sqlite" "UPDATE runs SET status = 'pending' WHERE id = '$B'"
out=$("$WETDEM" study check "$T/d" --repair 2>&1)
rc=$?
echo "$out" | grep -v '^info'
[ $rc -eq 1 ] && grep -qx "drift: run $A: done, but $T/d/runs/$A/run.h5: is the run file of run $B, not $A" <<<"$out" &&
  ok "a done run holding another run's file: found" || bad "another run's file: rc $rc: $out"
grep -qx "drift: run $B: $T/d/runs/$B/run.h5 is complete, but the run is pending in the catalogue" <<<"$out" &&
  grep -qx "repaired: run $B: recorded as done with the results of $T/d/runs/$B/run.h5" <<<"$out" &&
  [ "$(status_of "$T/d" "$B")" = done ] && [ "$(status_of "$T/d" "$A")" = pending ] &&
  ok "a complete run file of a run not done: found, and adopted by --repair" || bad "adopt: $("$WETDEM" study status "$T/d")"

# --- a catalogue whose header is destroyed ---------------------------------------------------------
cp -a "$T/ref" "$T/e"
printf 'this is no database' | dd of="$T/e/catalogue.sqlite" bs=1 conv=notrunc status=none
out=$("$WETDEM" study check "$T/e" 2>&1)
rc=$?
[ $rc -eq 1 ] && grep -q "^drift: catalogue: .*file is not a database" <<<"$out" &&
  ok "a destroyed catalogue: exit 1: $(head -1 <<<"$out")" || bad "destroyed catalogue: rc $rc: $out"

# --- damaged checkpoints: the previous one, or a restart, and the catalogue says which ---------------
"$WETDEM" study run "$STUDY" "${SETS[@]}" --dir "$T/k" --jobs 2 --checkpoint-every 1 --quiet >"$T/k.log" 2>&1 &
mgr=$!
pids+=($mgr)
# Killed once both runs have two checkpoints, the newest and the one before it (in deposition:
# the dry run shears for a few seconds only; test_study.sh resumes from both phases). Each run is
# stopped (SIGSTOP) as soon as it has both files and is not between the two renames of a write
# (tests/cli/proc_common.sh), so neither can finish or write a third while the other catches up.
campaign_runs() { run_processes "$T/k" "$mgr"; }
rotated() {  # run $1 has checkpoint.h5 and checkpoint.prev.h5; 2: it finished
  [ -f "$T/k/runs/$1/run.h5" ] && return 2
  [ -f "$T/k/runs/$1/checkpoint.prev.h5" ] && [ -f "$T/k/runs/$1/checkpoint.h5" ]
}
stop_at 300 2 campaign_runs rotated
case $? in
  0) ;;
  2) bad "precondition missed: run $MISSED finished before it had two checkpoints" ;;
  *) bad "the runs did not write two checkpoints each in 300 s" ;;
esac
kill -KILL $mgr
wait $mgr 2>/dev/null
wait_for 60 no_runs_of "$T/k" || bad "runs outlived their manager: $(run_processes "$T/k")"
[ "$(status_count "$T/k" done)" -eq 0 ] && [ -f "$T/k/runs/$A/checkpoint.h5" ] && [ -f "$T/k/runs/$B/checkpoint.h5" ] &&
  ok "killed with both runs unfinished, each with two checkpoints" ||
  bad "a run finished before the kill, or lost its checkpoint: $(ls "$T"/k/runs/*)"
size_a=$(stat -c %s "$T/k/runs/$A/checkpoint.h5")
truncate -s $((size_a / 2)) "$T/k/runs/$A/checkpoint.h5"
damage "$T/k/runs/$B/checkpoint.h5"
damage "$T/k/runs/$B/checkpoint.prev.h5"
out=$("$WETDEM" study check "$T/k" 2>&1)
rc=$?
echo "$out"
[ $rc -eq 1 ] && [ "$(grep -c '^drift' <<<"$out")" -eq 3 ] &&
  grep -qx "drift: run $A: checkpoint $T/k/runs/$A/checkpoint.h5 does not verify: truncated: $((size_a / 2)) of the $size_a bytes written" <<<"$out" &&
  grep -q "^drift: run $B: checkpoint $T/k/runs/$B/checkpoint.prev.h5 does not verify: damaged: its bytes do not match" <<<"$out" &&
  [ "$(grep -c "recorded running, but no process here holds its lock" <<<"$out")" -eq 2 ] &&
  ok "study check finds the 3 damaged checkpoints and the 2 killed runs (info)" || bad "check of checkpoints: rc $rc"
"$WETDEM" study run "$STUDY" "${SETS[@]}" --dir "$T/k" --jobs 2 --checkpoint-every 1 --quiet >"$T/k2.log" 2>&1 ||
  bad "resume: $(tail -3 "$T/k2.log")"
msg_a=$(sqlite3 "$T/k/catalogue.sqlite" "SELECT message FROM attempts WHERE run_id = '$A' ORDER BY attempt DESC LIMIT 1")
from_a=$(sqlite3 "$T/k/catalogue.sqlite" "SELECT resumed_from > 0 FROM attempts WHERE run_id = '$A' ORDER BY attempt DESC LIMIT 1")
echo "run $A: $msg_a"
[[ "$msg_a" =~ ^recovery:\ checkpoint.h5\ does\ not\ verify\ \(truncated:\ [0-9]+\ of\ the\ [0-9]+\ bytes\ written\),\ set\ aside\ as\ checkpoint.h5.damaged\;\ resumed\ from\ checkpoint.prev.h5\ \((deposition|shear)\ t\ =\ [0-9.e-]+\ s\)$ ]] &&
  [ "$from_a" = 1 ] && ok "truncated checkpoint: the run resumed from checkpoint.prev.h5, recorded in its attempt" ||
  bad "recovery of $A: '$msg_a' (resumed_from > 0: $from_a)"
msg_b=$(sqlite3 "$T/k/catalogue.sqlite" "SELECT message FROM attempts WHERE run_id = '$B' ORDER BY attempt DESC LIMIT 1")
from_b=$(sqlite3 "$T/k/catalogue.sqlite" "SELECT resumed_from FROM attempts WHERE run_id = '$B' ORDER BY attempt DESC LIMIT 1")
echo "run $B: $msg_b"
[[ "$msg_b" =~ ^recovery:\ checkpoint.h5\ does\ not\ verify\ \(damaged:.*\),\ set\ aside\ as\ checkpoint.h5.damaged\;\ checkpoint.prev.h5\ does\ not\ verify\ \(damaged:.*\),\ set\ aside\ as\ checkpoint.prev.h5.damaged\;\ restarted\ from\ the\ beginning$ ]] &&
  [ "$from_b" = "-1.0" ] && ok "both checkpoints damaged: the run restarted, recorded in its attempt" ||
  bad "recovery of $B: '$msg_b' (resumed_from $from_b)"
grep -q "^wetdem: run $A: checkpoint.h5 does not verify (truncated: " "$T/k/runs/$A/log.txt" &&
  ok "the worker said it with the run id in the run's log" || bad "log of $A: $(tail -3 "$T/k/runs/$A/log.txt")"
st=$("$WETDEM" study status "$T/k")
grep "^$A" <<<"$st" | grep -q " done .*recovery: checkpoint.h5 does not verify (truncated: .*resumed from checkpoint.prev.h5" &&
  grep "^$B" <<<"$st" | grep -q " done .*recovery: .*restarted from the beginning" &&
  ok "study status shows which" || bad "status: $st"
same_as_reference "$T/k" "killed, checkpoints damaged, resumed"
out=$("$WETDEM" study check "$T/k" 2>&1)
[ $? -eq 0 ] && [ "$(grep -c 'a damaged file set aside' <<<"$out")" -eq 3 ] && ok "afterwards the study checks clean, the 3 damaged checkpoints kept aside (info)" ||
  bad "check after resume: $out"

no_hdf5_stacks "$T"/*.log "$T"/*.out "$T"/c/runs/*/log.txt "$T"/k/runs/*/log.txt
finish
