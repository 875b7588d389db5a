#!/usr/bin/env bash
# wetdem study, end to end on configs/studies/ci.toml (a few short runs on the CI cell):
#  - `study plan` lists the runs and creates nothing;
#  - a single run stopped by SIGTERM during deposition writes a checkpoint, and --resume finishes
#    it bit-identically; SIGTERM to a manager stops its runs after their checkpoints;
#  - a campaign killed with SIGKILL at a moment when a run is done and another has a checkpoint
#    during shear, then resumed by two managers at once, ends with results identical to an
#    uninterrupted campaign; no finished run is run again and no run is run by both managers;
#  - bad study input is one line and exit 2;
#  - scene axes are columns of plan, status, results and the report; status shows a running run's
#    wall time and what is left of the campaign.
# Each moment is reached by construction: the run is stopped (SIGSTOP) as soon as the state is
# there, then signalled or killed (tests/cli/proc_common.sh).
# Usage: test_study.sh WETDEM SOURCE_DIR
set -u
WETDEM=$1
SRC=$2
STUDY=$SRC/configs/studies/ci.toml
T=$(mktemp -d)
trap 'pkill -KILL -P $$ 2>/dev/null; rm -rf "$T"' EXIT
source "$(dirname "$0")/proc_common.sh"
fails=0
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }

# The numbers a run produced, without timings: its series, surface profiles and fields, as CSV
# with 17 significant digits.
fingerprint() {
  local h5=$1
  for d in $("$WETDEM" export "$h5" | grep -E '^/(series|surface|fields|stationarity)'); do
    echo "$d"
    "$WETDEM" export "$h5" "$d"
  done
}
# The results CSV without the columns that depend on the machine's speed.
physics_results() {
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) keep[i] = ($i !~ /wall_seconds|particle_steps_per_second/) }
           { line = ""; for (i = 1; i <= NF; i++) if (keep[i]) line = line $i ","; print line }' "$1"
}
status_count() {  # how many runs of the status table are in state $2
  "$WETDEM" study status "$1" | awk -v s="$2" '$6 == s' | wc -l
}

# --- plan ------------------------------------------------------------------------------------
"$WETDEM" study plan "$STUDY" --dir "$T/ref" >"$T/plan.txt" 2>&1 || bad "study plan failed: $(cat "$T/plan.txt")"
n_runs=$(grep -cE '^[0-9a-f]{16} ' "$T/plan.txt")
[ "$n_runs" -ge 3 ] && ok "plan lists $n_runs runs" || bad "plan lists $n_runs runs: $(cat "$T/plan.txt")"
[ ! -e "$T/ref" ] && ok "plan created nothing" || bad "plan created $T/ref"
grep -q "Bo = 9" "$T/plan.txt" && ok "plan states the Bond convention" || bad "no Bond convention in the plan"

# --- bad input ---------------------------------------------------------------------------------
printf '[study]\nname = "x"\nbase = "../ci.toml"\n[sweep]\nbond = [1]\ngamma = [0.1]\n' >"$SRC/configs/studies/.bad_test_$$.toml"
out=$("$WETDEM" study plan "$SRC/configs/studies/.bad_test_$$.toml" 2>&1)
rc=$?
rm -f "$SRC/configs/studies/.bad_test_$$.toml"
[ $rc -eq 2 ] && [ "$(echo "$out" | wc -l)" -eq 1 ] && echo "$out" | grep -q ':[0-9]*:[0-9]*:' &&
  ok "bond and gamma together: exit 2, one line: $out" || bad "bad study: rc $rc: $out"

# --- scene axes: columns of plan, status, results and the report (registered, nothing run) -------
cat >"$T/axes.toml" <<EOF
[study]
name = "axes"
base = "$(cd "$SRC" && pwd)/configs/ci.toml"
set = ["output.fields.every=0.005", "output.fields.window=[0.5, 1.0]"]
[sweep]
gamma = [0, 0.08]
[[sweep.linked]]
"cell.size_dp" = [[10, 12, 12], [10, 16, 12]]
"cell.fill_height_dp" = [8, 6]
[[sweep.point]]
gamma = 0.04
set = ["cell.walls=flat"]
EOF
"$WETDEM" study plan "$T/axes.toml" --dir "$T/axes" >"$T/axes_plan.txt" 2>"$T/axes_plan.err" || bad "plan with scene axes: $(cat "$T/axes_plan.err")"
[ ! -s "$T/axes_plan.err" ] && grep -q "^id .* V cell.size_dp  *cell.fill_height_dp cell.walls  *A_n" "$T/axes_plan.txt" &&
  [ "$(grep -cE '^[0-9a-f]{16} .* \[10, 16, 12\] 6  *rough ' "$T/axes_plan.txt")" -eq 2 ] &&
  [ "$(grep -cE '^[0-9a-f]{16} .* \[10, 12, 12\] 8  *flat ' "$T/axes_plan.txt")" -eq 1 ] &&
  grep -q "^estimated cost of the runs not done: " "$T/axes_plan.txt" &&
  ok "plan: a column per swept scene key, the cost" || bad "plan with scene axes: $(cat "$T/axes_plan.txt")"
"$WETDEM" study submit "$T/axes.toml" --backend slurm --dir "$T/axes" --dry-run >/dev/null 2>&1 || bad "registering the axes study"
"$WETDEM" study results "$T/axes" >"$T/axes.csv"
head -1 "$T/axes.csv" | grep -q "^study,id,bond,gamma,rho_p,v_shear,damping_an,seed,replica,status,git_commit,host,cell.size_dp,cell.fill_height_dp,cell.walls" &&
  [ "$(grep -c ',pending,,,"\[10, 16, 12\]",6,rough' "$T/axes.csv")" -eq 2 ] &&
  ok "results: the scene columns, quoted where they hold commas" || bad "results with scene axes: $(cat "$T/axes.csv")"
"$WETDEM" study status "$T/axes" | grep -qE '^[0-9a-f]{16} .* \[10, 16, 12\] 6  *rough  *pending ' &&
  ok "status: the scene columns" || bad "status with scene axes: $("$WETDEM" study status "$T/axes")"
"$WETDEM" study report "$T/axes" >/dev/null 2>&1
grep -q "<th><code>cell.size_dp</code></th><th><code>cell.fill_height_dp</code></th><th><code>cell.walls</code></th>" "$T/axes/report/report.html" &&
  ok "report: the scene columns in the run table" || bad "report without the scene columns"

# --- the reference campaign, uninterrupted ------------------------------------------------------
"$WETDEM" study run "$STUDY" --dir "$T/ref" --jobs 2 --quiet >"$T/ref.log" 2>&1 || bad "reference campaign failed: $(tail -3 "$T/ref.log")"
[ "$(status_count "$T/ref" done)" -eq "$n_runs" ] && ok "reference: $n_runs runs done" || bad "reference: $("$WETDEM" study status "$T/ref")"
"$WETDEM" study results "$T/ref" >"$T/ref.csv" || bad "study results failed"
[ "$(wc -l <"$T/ref.csv")" -eq $((n_runs + 1)) ] && head -1 "$T/ref.csv" | grep -q A_over_A0_stationary &&
  ok "results: header and $n_runs rows" || bad "results: $(cat "$T/ref.csv")"
# Each run names the binary that ran it: the commit `wetdem --version` reports, and this host.
commit=$("$WETDEM" --version | sed -n 's/.*(git \(.*\))$/\1/p')
[ -n "$commit" ] && [ "$(awk -F, -v c="$commit" -v h="$(hostname)" 'NR > 1 && $11 == c && $12 == h' "$T/ref.csv" | wc -l)" -eq "$n_runs" ] &&
  ok "results: every run's git commit ($commit) and host" || bad "results: git_commit/host columns: $(cut -d, -f10-12 "$T/ref.csv")"
# Running it again does nothing: every run is done.
"$WETDEM" study run "$STUDY" --dir "$T/ref" --quiet >"$T/again.log" 2>&1
"$WETDEM" study status "$T/ref" | awk '$6 == "done" && $10 != 1' | grep -q . && bad "a done run was run again" || ok "rerun of a finished study runs nothing"

# --- one run: SIGTERM writes a checkpoint, --resume finishes bit-identically ----------------------
id=$(head -2 "$T/ref.csv" | tail -1 | cut -d, -f2)
scene="$T/ref/runs/$id/scene.toml"
"$WETDEM" run "$scene" --out "$T/single" --checkpoint-every 1 --quiet --status-lines >"$T/single.out" 2>"$T/single.err" &
pid=$!
# Stopped during deposition (the campaign below is killed during shear: both phases resume): the
# run is stopped at its first checkpoint, in deposition, signalled, and continued.
single() { echo "$pid single"; }
in_deposition() {
  log_has "$T/single.out" "phase=shear" || has_exited "$pid" && return 2
  log_has "$T/single.out" "checkpoint phase=deposition"
}
stop_at 600 1 single in_deposition || bad "precondition missed: the run was not stopped at a checkpoint in deposition: $(tail -3 "$T/single.out")"
kill -TERM $pid
kill -CONT $pid
wait_exit $pid 120
rc=$?
[ $rc -eq 130 ] && [ -f "$T/single/checkpoint.h5" ] && [ ! -f "$T/single/run.h5" ] &&
  ok "SIGTERM: exit 130, checkpoint written, no run file" || bad "SIGTERM: rc $rc, $(ls "$T/single")"
"$WETDEM" run "$scene" --out "$T/single" --resume >"$T/resume.out" 2>"$T/resume.err" || bad "resume failed: $(cat "$T/resume.err")"
grep -q "resuming from .*: deposition at" "$T/resume.err" && ok "resumed from the checkpoint (deposition)" || bad "did not resume from deposition: $(cat "$T/resume.err")"
[ ! -f "$T/single/checkpoint.h5" ] && ok "checkpoint removed once the run file is written" || bad "checkpoint left behind"
if cmp -s <(fingerprint "$T/single/run.h5") <(fingerprint "$T/ref/runs/$id/run.h5"); then
  ok "interrupted + resumed run is bit-identical to the uninterrupted one"
else
  bad "resumed run differs: $(diff <(fingerprint "$T/single/run.h5") <(fingerprint "$T/ref/runs/$id/run.h5") | head -5)"
fi

# --- SIGTERM to the manager: its runs stop after writing checkpoints ---------------------------
"$WETDEM" study run "$STUDY" --dir "$T/term" --jobs 2 --checkpoint-every 1 --quiet >"$T/term.log" 2>&1 &
mgr=$!
# Both runs stopped at their first checkpoints, the manager signalled, each run continued once
# the SIGTERM it passes on is pending there.
term_runs() { run_processes "$T/term" "$mgr"; }
checkpointed() {  # run $1 has a checkpoint; 2: it finished
  [ -f "$T/term/runs/$1/run.h5" ] && return 2
  [ -f "$T/term/runs/$1/checkpoint.h5" ]
}
stop_at 600 2 term_runs checkpointed || bad "precondition missed: 2 runs were not stopped at checkpoints (${MISSED:+run $MISSED finished})"
st=$("$WETDEM" study status "$T/term" 2>/dev/null)
# A run that has written a checkpoint (--checkpoint-every 1) has run for at least 1 s of wall
# time: status shows it while it runs (wall_s, column 11; the run is stopped, so whether its
# manager has read the checkpoint's status line yet is not asked), and what is left of the campaign.
echo "$st" | awk '$6 == "running" && $11 >= 1' | grep -q . &&
  ok "status shows a running run's wall time so far: $(echo "$st" | awk '$6 == "running" { print $1, $11 " s"; exit }')" ||
  bad "no wall time of a running run: $st"
echo "$st" | grep -qE "^about [0-9.e+-]+ core-hours left in [0-9]+ runs? .*; at 2 runs at once it ends in .*, about 20[0-9-]+T[0-9:]+Z$" &&
  ok "status says what is left: $(echo "$st" | tail -1)" || bad "no estimate: $st"
kill -TERM $mgr
for p in "${STOPPED[@]}"; do continue_when_pending "$p" 15 60 || bad "the manager did not pass SIGTERM on to run pid $p in 60 s"; done
wait_exit $mgr 300
rc=$?
n_int=$("$WETDEM" study status "$T/term" | awk '$6 == "interrupted"' | wc -l)
n_ckpt=$(ls "$T"/term/runs/*/checkpoint.h5 2>/dev/null | wc -l)
[ $rc -eq 130 ] && [ "$n_int" -eq 2 ] && [ "$n_ckpt" -eq 2 ] &&
  ok "SIGTERM to the manager: exit 130, its 2 runs interrupted with checkpoints" ||
  bad "SIGTERM to the manager: rc $rc, $n_int interrupted, $n_ckpt checkpoints"

# --- the campaign killed with SIGKILL, resumed by two managers ----------------------------------
"$WETDEM" study run "$STUDY" --dir "$T/kill" --jobs 2 --checkpoint-every 1 --quiet >"$T/kill.log" 2>&1 &
mgr=$!
# Killed once a run is done and another has written a checkpoint during shear: the first run with
# a shear checkpoint is stopped (the other slot runs on to a done run), then the manager killed.
kill_runs() { run_processes "$T/kill" "$mgr"; }
kq() { sqlite3 -cmd '.timeout 10000' "$T/kill/catalogue.sqlite" "$1" 2>/dev/null; }
shear_checkpointed() {  # run $1 has a checkpoint during shear; 2: it finished
  [ -f "$T/kill/runs/$1/run.h5" ] && return 2
  log_sheared "$T/kill/runs/$1/log.txt" && [ "$(kq "SELECT checkpoint_phase FROM runs WHERE id = '$1'")" = shear ]
}
one_done() { [ "$(kq "SELECT count(*) FROM runs WHERE status = 'done'")" -ge 1 ]; }
stop_at 900 1 kill_runs shear_checkpointed || bad "precondition missed: no run stopped at a shear checkpoint (${MISSED:+run $MISSED finished})"
wait_for 900 one_done || bad "no run done in 900 s: $("$WETDEM" study status "$T/kill")"
kill -0 "${STOPPED[@]}" 2>/dev/null && is_stopped "${STOPPED[@]}" || bad "precondition missed: the stopped run is gone"
kill -KILL $mgr
wait $mgr 2>/dev/null
workers_gone() { ! pgrep -f "$T/kill/runs" >/dev/null; }
wait_for 60 workers_gone && ok "SIGKILL of the manager took its workers with it" || bad "workers survived their manager"
done_before=$("$WETDEM" study status "$T/kill" | awk '$6 == "done" { print $1 }' | sort)
n_done_before=$(echo "$done_before" | grep -c .)
echo "killed with $n_done_before run(s) done: $(echo $done_before)"
"$WETDEM" study status "$T/kill" | grep -q "interrupted" && ok "status shows the killed runs as interrupted" || bad "status: $("$WETDEM" study status "$T/kill")"
declare -A mtime
for r in $done_before; do mtime[$r]=$(stat -c %.9Y "$T/kill/runs/$r/run.h5"); done
# One unfinished run gets a scene that no longer matches its id: that run fails with the reason,
# the others go on; it stays failed until --retry-failed.
victim=$("$WETDEM" study status "$T/kill" | awk '$6 == "interrupted" || $6 == "pending" { print $1; exit }')
cp "$T/kill/runs/$victim/scene.toml" "$T/victim.toml"
sed -i 's/^duration = .*/duration = 0.06/' "$T/kill/runs/$victim/scene.toml"
# Two managers at once on the same study.
"$WETDEM" study run "$STUDY" --dir "$T/kill" --jobs 1 --checkpoint-every 1 --quiet >"$T/m1.log" 2>&1 &
m1=$!
"$WETDEM" study run "$STUDY" --dir "$T/kill" --jobs 1 --checkpoint-every 1 --quiet >"$T/m2.log" 2>&1 &
m2=$!
wait $m1
wait $m2
# Runs skipped because the other manager held them are done by then; a last pass picks up any
# run whose manager exited before another finished (there should be none left).
"$WETDEM" study run "$STUDY" --dir "$T/kill" --quiet >"$T/m3.log" 2>&1
[ $? -eq 1 ] && ok "a campaign with a failed run exits 1" || bad "exit code with a failed run"
[ "$(status_count "$T/kill" done)" -eq $((n_runs - 1)) ] && ok "the other runs went on to the end" || bad "after the failure: $("$WETDEM" study status "$T/kill")"
"$WETDEM" study status "$T/kill" | grep "^$victim" | grep -q "failed .*run id" &&
  ok "the failed run is recorded with its reason" || bad "failure not recorded: $("$WETDEM" study status "$T/kill" | grep "^$victim")"
cp "$T/victim.toml" "$T/kill/runs/$victim/scene.toml"
"$WETDEM" study run "$STUDY" --dir "$T/kill" --quiet >"$T/m4.log" 2>&1
"$WETDEM" study status "$T/kill" | grep "^$victim" | grep -q " failed " && ok "without --retry-failed a failed run stays failed" || bad "failed run was retried"
"$WETDEM" study run "$STUDY" --dir "$T/kill" --retry-failed --quiet >"$T/m5.log" 2>&1 || bad "--retry-failed: $(tail -2 "$T/m5.log")"
[ "$(status_count "$T/kill" done)" -eq "$n_runs" ] && ok "resumed campaign: all runs done after --retry-failed" || bad "resumed: $("$WETDEM" study status "$T/kill")"
for r in $done_before; do
  [ "${mtime[$r]}" = "$(stat -c %.9Y "$T/kill/runs/$r/run.h5")" ] || bad "finished run $r was rewritten"
done
[ "$n_done_before" -ge 1 ] && ok "no finished run was run again ($n_done_before checked)"
# Attempts: a run done before the kill has 1, a run interrupted by it 2 (never 3: one manager each).
# The victim has 3 (killed, failed, retried).
attempts_bad=$("$WETDEM" study status "$T/kill" | awk -v v="$victim" '$6 == "done" && (($1 != v && ($10 < 1 || $10 > 2)) || ($1 == v && $10 != 3)) { print $1, $10 }')
[ -z "$attempts_bad" ] && ok "no run was run twice after the kill (one attempt each, the retried one excepted)" || bad "attempts: $attempts_bad"
grep -h "resuming from" "$T"/kill/runs/*/log.txt 2>/dev/null | grep -q ": shear at" && ok "interrupted runs resumed from checkpoints during shear" || bad "no run resumed from a shear checkpoint"
"$WETDEM" study results "$T/kill" >"$T/kill.csv"
if cmp -s <(physics_results "$T/ref.csv") <(physics_results "$T/kill.csv"); then
  ok "results of the killed and resumed campaign are identical to the uninterrupted one"
else
  bad "results differ: $(diff <(physics_results "$T/ref.csv") <(physics_results "$T/kill.csv"))"
fi
same=1
for d in "$T"/ref/runs/*/; do
  r=$(basename "$d")
  cmp -s <(fingerprint "$T/ref/runs/$r/run.h5") <(fingerprint "$T/kill/runs/$r/run.h5") || { same=0; bad "run $r differs"; }
done
[ $same -eq 1 ] && ok "every run file's series and fields are bit-identical"

# --- adding a point runs only the new run; the old ones stay ----------------------------------
declare -A ref_mtime
for d in "$T"/ref/runs/*/; do r=$(basename "$d"); ref_mtime[$r]=$(stat -c %.9Y "$d/run.h5"); done
"$WETDEM" study run "$STUDY" --dir "$T/ref" --set 'sweep.bond=[0, 8.564, 4.282]' --set 'sweep.v_shear=[0.016]' --quiet >"$T/add.log" 2>&1 ||
  bad "adding a point: $(tail -2 "$T/add.log")"
[ "$(ls "$T/ref/runs" | wc -l)" -eq $((n_runs + 1)) ] && ok "adding a point adds one run" || bad "runs: $(ls "$T/ref/runs")"
for r in "${!ref_mtime[@]}"; do
  [ "${ref_mtime[$r]}" = "$(stat -c %.9Y "$T/ref/runs/$r/run.h5")" ] || bad "old run $r was rewritten"
done
[ "$(status_count "$T/ref" done)" -eq $((n_runs + 1)) ] && ok "the old runs stay, the new one is done" || bad "after adding: $("$WETDEM" study status "$T/ref")"

echo "study tests: $fails failed"
[ $fails -eq 0 ]
