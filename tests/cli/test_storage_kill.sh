#!/usr/bin/env bash
# Storage faults, part 3 (issue 9): the catalogue survives SIGKILL at any point of a write.
#  - a helper (tests/support/catalogue_writer.cpp) loops over catalogue writes as a manager does
#    and is killed with SIGKILL at random moments of that loop (0 to 0.4 s after it reported its
#    first committed change, whatever the load), 40 times; after each kill the catalogue passes
#    PRAGMA integrity_check, every change is wholly there or not at all, and every change the
#    helper reported committed is there (a deliberately broken copy must fail the same check);
#  - the study manager is killed with SIGKILL at random moments (0.5 to 5.5 s after its start)
#    while its runs checkpoint every second, 8 times (fewer if the campaign ends first); after each kill the catalogue passes integrity_check, its runs, attempts and
#    results agree, and `study check` finds no drift but the one it is there to find (a complete
#    run.h5 not yet recorded); the same command then completes the campaign, bit-identical to an
#    undisturbed one;
#  - a run whose manager was killed after its worker renamed run.h5 into place is recorded as done
#    by the next manager, not run again.
# The kill times come from bash's RANDOM seeded with WETDEM_TEST_SEED (printed; default: the time).
# Usage: test_storage_kill.sh WETDEM SOURCE_DIR CATALOGUE_WRITER
set -u
WETDEM=$1
SRC=$2
WRITER=$3
T=$(mktemp -d)
pids=()
trap 'for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null; done; rm -rf "$T"' EXIT
source "$(dirname "$0")/storage_common.sh"
seed=${WETDEM_TEST_SEED:-$(date +%s)}
RANDOM=$seed
echo "seed $seed (WETDEM_TEST_SEED=$seed reproduces the kill times)"

# --- the catalogue written and killed ------------------------------------------------------------
db=$T/writer.sqlite
verified=0
writer_lines() { [ -f "$T/writer.log" ] && wc -l <"$T/writer.log" || echo 0; }
writing() { [ "$(writer_lines)" -gt "$lines_before" ]; }
in_loop=0
for k in $(seq 1 40); do
  lines_before=$(writer_lines)
  "$WRITER" write "$db" >>"$T/writer.log" 2>>"$T/writer.err" &
  w=$!
  pids+=($w)
  # In its loop (it has reported a committed change), then a random moment of it.
  wait_for 60 writing && in_loop=$((in_loop + 1))
  sleep "0.$(printf '%03d' $((RANDOM % 400)))"
  kill -KILL $w
  wait $w 2>/dev/null
  if out=$("$WRITER" verify "$db" "$T/writer.log"); then
    verified=$((verified + 1))
  else
    bad "after kill $k: $out"
  fi
done
[ $verified -eq 40 ] && ok "40 SIGKILLs of a catalogue writer: $(tail -1 <<<"$out" | sed 's/^catalogue_writer verify: //')" ||
  bad "$verified of 40 kills verified"
[ $in_loop -eq 40 ] || bad "precondition missed: only $in_loop of the 40 writers reached their write loop in 60 s"
[ ! -s "$T/writer.err" ] || bad "the writer printed errors: $(head -3 "$T/writer.err")"
# The check must be able to fail: a results row removed (a set_results half there), and a run
# whose status disagrees with its last attempt.
cp "$db" "$T/broken.sqlite"
sqlite3 "$T/broken.sqlite" "DELETE FROM results WHERE rowid = (SELECT min(rowid) FROM results);
                           UPDATE runs SET status = 'done' WHERE id = (SELECT id FROM runs ORDER BY id LIMIT 1)"
out=$("$WRITER" verify "$T/broken.sqlite" "$T/writer.log")
[ $? -eq 1 ] && grep -q "of 20 result keys" <<<"$out" && ok "the check fails on a catalogue broken on purpose" || bad "negative control: $out"

# --- the study manager killed at random moments -----------------------------------------------------
reference_campaign
D=$T/k
q() { sqlite3 "$D/catalogue.sqlite" "$1"; }
consistent() {  # $1: after what
  local bad_n=0
  [ "$(q 'PRAGMA integrity_check')" = ok ] || { bad "$1: integrity_check: $(q 'PRAGMA integrity_check')"; bad_n=1; }
  # begin_attempt: attempts counted and recorded together.
  n=$(q "SELECT count(*) FROM runs r WHERE r.attempts != (SELECT count(*) FROM attempts a WHERE a.run_id = r.id)
         OR r.attempts != coalesce((SELECT max(attempt) FROM attempts a WHERE a.run_id = r.id), 0)")
  [ "$n" -eq 0 ] || { bad "$1: $n run(s) whose attempt count disagrees with their attempts"; bad_n=1; }
  # end_attempt, mark_stale, adopt_run_file: a run's status and its last attempt together.
  n=$(q "SELECT count(*) FROM runs r JOIN attempts a ON a.run_id = r.id AND a.attempt = r.attempts
         WHERE (r.status = 'running') != (a.ended IS NULL) OR (a.ended IS NOT NULL AND a.outcome != r.status)")
  [ "$n" -eq 0 ] || { bad "$1: $n run(s) whose status disagrees with their last attempt"; bad_n=1; }
  # A done run has its results (stored before it is marked done).
  n=$(q "SELECT count(*) FROM runs WHERE status = 'done' AND id NOT IN (SELECT run_id FROM results)")
  [ "$n" -eq 0 ] || { bad "$1: $n done run(s) without results"; bad_n=1; }
  out=$("$WETDEM" study check "$D" 2>&1)
  drift=$(grep '^drift' <<<"$out" | grep -vE 'is complete, but the run is (running|interrupted) in the catalogue')
  [ -z "$drift" ] || { bad "$1: study check: $drift"; bad_n=1; }
  return $bad_n
}
no_workers() { ! pgrep -f "$D/runs" >/dev/null; }
# The campaign's progress as the catalogue records it: each run's checkpoint (phase and time, from
# the manager's checkpoint lines) and whether it is done (not running/interrupted, which a manager
# changes at its start without any work). A kill waits for it to move past what the previous
# manager left, so every kill comes after new work, however fast or loaded the machine: the
# campaign's checkpoints (one a second per run) decide how many kills it allows, not a clock.
progress() { [ -f "$D/catalogue.sqlite" ] && q "SELECT group_concat(coalesce(checkpoint_phase, '') || coalesce(checkpoint_time, '') || (status = 'done'), ',') FROM runs" 2>/dev/null; }
moved() { [ "$(progress)" != "$before" ]; }
kills=0
all_consistent=1
for k in $(seq 1 8); do
  before=$(progress)
  "$WETDEM" study run "$STUDY" "${SETS[@]}" --dir "$D" --jobs 2 --checkpoint-every 1 --quiet >>"$T/k.log" 2>&1 &
  mgr=$!
  pids+=($mgr)
  # After the first new checkpoint (or finished run) of this manager, then a random 0 to 0.5 s: kills in
  # deposition, in shear and, as the runs progress, near their ends.
  wait_for 120 moved || bad "kill $k: the campaign made no progress in 120 s"
  delay="0.$(printf '%03d' $((RANDOM % 500)))"
  sleep "$delay"
  if ! kill -KILL $mgr 2>/dev/null; then
    wait $mgr
    echo "the campaign ended before kill $k"
    break
  fi
  wait $mgr 2>/dev/null
  kills=$((kills + 1))
  # Its workers die with it (PR_SET_PDEATHSIG); the next manager must not meet them.
  wait_for 60 no_workers || bad "workers outlived their manager: $(pgrep -af "$D/runs")"
  st=$(q "SELECT group_concat(status || ', ' || attempts || ' attempt(s), checkpoint ' ||
                  coalesce(checkpoint_phase || ' t = ' || round(checkpoint_time, 4), 'none'), '; ') FROM runs")
  echo "kill $k $delay s after its progress: $st"
  consistent "after kill $k" || all_consistent=0
done
[ $kills -ge 4 ] && [ $all_consistent -eq 1 ] &&
  ok "$kills SIGKILLs of the manager: after each the catalogue is sound and agrees with itself and the run files" ||
  bad "$kills kills, consistent: $all_consistent"
"$WETDEM" study run "$STUDY" "${SETS[@]}" --dir "$D" --jobs 2 --checkpoint-every 1 --quiet >>"$T/k.log" 2>&1 ||
  bad "the campaign after the kills: $(tail -3 "$T/k.log")"
consistent "at the end" && ok "at the end the catalogue is sound and every attempt closed" || true
[ "$(q "SELECT count(*) FROM attempts WHERE ended IS NULL")" -eq 0 ] || bad "open attempts at the end"
same_as_reference "$D" "manager killed $kills times at random moments, resumed"

# --- killed between the worker's rename and the record: adopted, not run again -----------------------------
A=$(echo $RUN_IDS | cut -d' ' -f1)
n_att=$(q "SELECT attempts FROM runs WHERE id = '$A'")
mtime=$(stat -c %.9Y "$D/runs/$A/run.h5")
# As the catalogue is when the manager dies after the worker's rename and before end_attempt.
q "UPDATE runs SET status = 'running' WHERE id = '$A';
   UPDATE attempts SET ended = NULL, outcome = NULL, message = NULL WHERE run_id = '$A' AND attempt = $n_att"
"$WETDEM" study run "$STUDY" "${SETS[@]}" --dir "$D" --jobs 2 >"$T/adopt.log" 2>&1 || bad "adopting: $(cat "$T/adopt.log")"
grep -q "wetdem study: run $A was complete (run.h5): recorded as done" "$T/adopt.log" &&
  [ "$(q "SELECT attempts || ' ' || status FROM runs WHERE id = '$A'")" = "$n_att done" ] &&
  [ "$(stat -c %.9Y "$D/runs/$A/run.h5")" = "$mtime" ] &&
  [ "$(q "SELECT outcome FROM attempts WHERE run_id = '$A' AND attempt = $n_att")" = done ] &&
  ok "a complete run.h5 left unrecorded is recorded as done by the next manager, not run again" ||
  bad "adoption: $(cat "$T/adopt.log"); $(q "SELECT * FROM attempts WHERE run_id = '$A'")"
same_as_reference "$D" "after the adoption"

no_hdf5_stacks "$T"/*.log "$D"/runs/*/log.txt
finish
