#!/usr/bin/env bash
# Storage faults, part 4 (issue 9): a study directory copied to another machine resumes there.
# A campaign (its study files in a directory of their own) is killed with SIGKILL when one run is
# done and the other has a checkpoint in shear; the study directory and the study files are copied
# elsewhere with cp -a and the originals moved away, so no absolute path of the first "machine"
# exists any more; the running attempt's pid is set to 1, a live process on any machine, so that
# nothing may judge liveness by pid; the copy is resumed under another host name (a UTS namespace,
# unshare --uts, as root; the host name stays when that is not allowed, said so). The done run is
# not run again, the interrupted one resumes from its checkpoint on the new host, the old host's
# attempt is closed as interrupted, and the results are bit-identical to an undisturbed campaign.
# Usage: test_storage_move.sh WETDEM SOURCE_DIR
set -u
WETDEM=$1
SRC=$2
T=$(mktemp -d)
pids=()
trap 'for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null; done; rm -rf "$T"' EXIT
source "$(dirname "$0")/storage_common.sh"

reference_campaign

# --- the first machine ---------------------------------------------------------------------------
mkdir -p "$T/first/configs/studies"
cp "$SRC/configs/ci.toml" "$T/first/configs/"
cp "$SRC/configs/studies/ci.toml" "$T/first/configs/studies/"
D1=$T/first/study
"$WETDEM" study run "$T/first/configs/studies/ci.toml" "${SETS[@]}" --dir "$D1" --jobs 1 --checkpoint-every 1 \
  --quiet >"$T/first.log" 2>&1 &
mgr=$!
pids+=($mgr)
# One run at a time: the second is stopped (SIGSTOP, tests/cli/proc_common.sh) as soon as the
# first is done and the catalogue has the second's checkpoint during shear, so that it cannot
# finish before the kill.
campaign_runs() { run_processes "$D1" "$mgr"; }
done_and_sheared() {  # another run is done and run $1 has a checkpoint during shear; 2: both done
  local n_done
  log_sheared "$D1/runs/$1/log.txt" || return 1  # not yet shearing
  n_done=$(sqlite3 -cmd '.timeout 10000' "$D1/catalogue.sqlite" "SELECT count(*) FROM runs WHERE status = 'done'")
  [ "$n_done" = 2 ] && return 2
  [ "$n_done" = 1 ] && [ ! -f "$D1/runs/$1/run.h5" ] && [ "$(checkpoint_phase "$D1" "$1")" = shear ]
}
stop_at 300 1 campaign_runs done_and_sheared
case $? in
  0) ;;
  2) bad "precondition missed: both runs finished before the second was stopped at a shear checkpoint" ;;
  *) bad "the first campaign did not get one run done and one in shear in 300 s" ;;
esac
kill -KILL $mgr
wait $mgr 2>/dev/null
wait_for 60 no_runs_of "$D1" || bad "runs outlived their manager: $(run_processes "$D1")"
DONE=$("$WETDEM" study status "$D1" | awk '$6 == "done" { print $1 }')
LEFT=$("$WETDEM" study status "$D1" | awk '$6 == "interrupted" { print $1 }')
old_host=$(sqlite3 "$D1/catalogue.sqlite" "SELECT host FROM attempts WHERE run_id = '$LEFT' AND ended IS NULL")
[ -n "$DONE" ] && [ -n "$LEFT" ] && [ -n "$old_host" ] &&
  ok "killed with run $DONE done and run $LEFT running on host $old_host" || bad "first machine: $("$WETDEM" study status "$D1")"
sqlite3 "$D1/catalogue.sqlite" "UPDATE attempts SET pid = 1 WHERE ended IS NULL"
mtime=$(stat -c %.9Y "$D1/runs/$DONE/run.h5")

# --- copied elsewhere, the originals gone ------------------------------------------------------------
mkdir -p "$T/second"
cp -a "$D1" "$T/second/moved-study"
cp -a "$T/first/configs" "$T/second/configs"
mv "$T/first" "$T/first.gone"
D2=$T/second/moved-study
S2=$T/second/configs/studies/ci.toml
out=$("$WETDEM" study check "$D2" 2>&1)
[ $? -eq 0 ] && grep -qx "info: run $LEFT: recorded running, but no process here holds its lock (killed; the next \`study run\` resumes it from its checkpoint)" <<<"$out" &&
  ok "the copy checks clean (its running attempt from the other machine as info)" || bad "check of the copy: $out"
[ "$(status_of "$D2" "$LEFT")" = interrupted ] && ok "study status in the copy: the other machine's run is interrupted" ||
  bad "status in the copy: $("$WETDEM" study status "$D2")"

# --- resumed there, under another host name ----------------------------------------------------------------
new_host=$old_host
if unshare --uts true 2>/dev/null; then
  new_host=wetdem-copy-host
  unshare --uts sh -c 'hostname "$0" && exec "$@"' "$new_host" \
    "$WETDEM" study run "$S2" "${SETS[@]}" --dir "$D2" --jobs 2 --checkpoint-every 1 --quiet >"$T/second.log" 2>&1 ||
    bad "resume in the copy: $(tail -3 "$T/second.log")"
else
  echo "note: unshare --uts is not permitted here: resumed under the same host name"
  "$WETDEM" study run "$S2" "${SETS[@]}" --dir "$D2" --jobs 2 --checkpoint-every 1 --quiet >"$T/second.log" 2>&1 ||
    bad "resume in the copy: $(tail -3 "$T/second.log")"
fi
q() { sqlite3 "$D2/catalogue.sqlite" "$1"; }
[ "$(q "SELECT outcome FROM attempts WHERE run_id = '$LEFT' AND host = '$old_host' ORDER BY attempt DESC LIMIT 1")" = interrupted ] &&
  ok "the attempt of host $old_host (pid 1, alive) was closed as interrupted once its lock was found free" ||
  bad "old attempt: $(q "SELECT * FROM attempts WHERE run_id = '$LEFT'")"
last=$(q "SELECT host || ' ' || outcome || ' ' || (resumed_from > 0) FROM attempts WHERE run_id = '$LEFT' ORDER BY attempt DESC LIMIT 1")
[ "$last" = "$new_host done 1" ] && grep -q "resuming from $D2/runs/$LEFT/checkpoint.h5: shear at" "$D2/runs/$LEFT/log.txt" &&
  ok "run $LEFT resumed from its shear checkpoint on host $new_host and finished" || bad "resumed attempt: $last"
[ "$(q "SELECT attempts FROM runs WHERE id = '$DONE'")" -eq 1 ] && [ "$(stat -c %.9Y "$D2/runs/$DONE/run.h5")" = "$mtime" ] &&
  ok "the run done on the first machine was not run again" || bad "done run was rerun"
h5dump -a /provenance/host "$D2/runs/$LEFT/run.h5" | grep -q "\"$new_host\"" && ok "its run file records host $new_host" ||
  bad "provenance host: $(h5dump -a /provenance/host "$D2/runs/$LEFT/run.h5" | grep '"')"
same_as_reference "$D2" "copied to another path and host, resumed"
out=$("$WETDEM" study check "$D2" 2>&1)
[ $? -eq 0 ] && ok "the copy checks clean at the end" || bad "final check: $out"

no_hdf5_stacks "$T"/*.log "$D2"/runs/*/log.txt
finish
