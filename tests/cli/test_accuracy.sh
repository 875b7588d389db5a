#!/usr/bin/env bash
# wetdem bench accuracy, end to end on a tiny accuracy file (the CI cell, 0.02 s of shear, a
# reference and three variants):
#  - every run finishes, the table is printed with one row per variant, accuracy.csv has them
#    all with finite errors for A/A0, and the SVG plots are written;
#  - the skin variant changes only the order of round-off: its errors are small;
#  - SIGTERM to the manager while two runs are going (each stopped, SIGSTOP, once it is a second
#    of CPU time into its run: tests/cli/proc_common.sh) exits 130 with the runs checkpointed, and
#    the same command then finishes with the same table as an uninterrupted campaign (bit for bit);
#  - run again, nothing is rerun (the run files keep their mtime) and the table is the same;
#  - the same file with replicas = 2: --plan lists 8 runs, replica 1 on seed 2, and writes nothing;
#    --table-only finds the 4 runs above as replica 0 (the same runs) and says "no replicas";
#  - a bad accuracy file is exit 2 with file:line:col and nothing run.
# Usage: test_accuracy.sh WETDEM SOURCE_DIR
set -u
WETDEM=$1
SRC=$2
T=$(mktemp -d)
pid=""
trap '[ -n "$pid" ] && kill -KILL $pid 2>/dev/null; rm -rf "$T"' EXIT
source "$(dirname "$0")/proc_common.sh"
fails=0
# The number of the column named $2 in the header of the CSV file $1 (the labels here have no
# commas, so a plain split is right).
col() { head -1 "$1" | tr ',' '\n' | grep -n -x "$2" | cut -d: -f1; }
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }

cat >"$T/acc.toml" <<EOT
[accuracy]
scene = "$SRC/configs/ci.toml"
set = ["simulation.duration=0.02", "cell.deposition.max_duration=0.06",
       "output.fields.every=0.004", "output.fields.window=[0.008, 0.02]", "output.series.every=0.002"]
threads = 1
jobs = 2
[reference]
set = ["simulation.dt=1e-6"]
[[knob]]
name = "time step"
key = "simulation.dt"
values = [2e-6]
[[knob]]
name = "skin"
key = "simulation.skin"
values = [2e-4]
[[knob]]
name = "CG cell"
key = "output.fields.cell_dp"
values = [2.0]
EOT

"$WETDEM" bench accuracy "$T/acc.toml" -o "$T/a" >"$T/a.out" 2>"$T/a.err"
rc=$?
[ $rc -eq 0 ] && ok "bench accuracy finished" || bad "bench accuracy: rc $rc $(tail -3 "$T/a.err")"
rows=$(grep -c -E '^(reference|time step|skin|CG cell) ' "$T/a.out")
[ "$rows" -eq 4 ] && ok "the table has the reference and 3 variants" || bad "table rows $rows: $(cat "$T/a.out")"
[ -s "$T/a/accuracy.svg" ] && [ -s "$T/a/accuracy_A.svg" ] && grep -q "<svg" "$T/a/accuracy.svg" &&
  ok "plots written" || bad "plots missing"
n=$(tail -n +2 "$T/a/accuracy.csv" | wc -l)
[ "$n" -eq 4 ] && ok "accuracy.csv has 4 rows" || bad "accuracy.csv: $(cat "$T/a/accuracy.csv")"
ea=$(col "$T/a/accuracy.csv" A_over_A0_error)
finite=$(tail -n +2 "$T/a/accuracy.csv" | awk -F, -v c="$ea" '{ if ($c + 0 == $c && $c != "nan") c2++ } END { print c2 + 0 }')
[ "$finite" -eq 4 ] && ok "every row has a finite A/A0 error" || bad "A/A0 errors (column $ea): $(cat "$T/a/accuracy.csv")"
skin_err=$(grep '^"skin"' "$T/a/accuracy.csv" | awk -F, -v c="$ea" '{ e = $c; if (e < 0) e = -e; print (e < 0.01) ? "small" : e }')
[ "$skin_err" = small ] && ok "the skin variant's A/A0 error is below 0.01" || bad "skin A/A0 error $skin_err"

# Interrupted and resumed: the same table as the uninterrupted campaign.
"$WETDEM" bench accuracy "$T/acc.toml" -o "$T/b" --checkpoint-every 1000 >"$T/b1.out" 2>"$T/b1.err" &
pid=$!
# Each of the two runs stopped once it is inside its run (its SIGTERM handler is in place) and has
# used a second of CPU time, whatever the load: a SIGTERM then finds it depositing, and it writes
# a checkpoint of that phase. The manager is signalled, and each run continued once the SIGTERM
# the manager passes on is pending there.
acc_runs() { run_processes "$T/b" "$pid"; }
into_run() {  # run $1 (pid $2) is a second into its run; 2: it finished
  [ -f "$T/b/runs/$1/run.h5" ] && return 2
  catches "$2" 15 && [ "$(cpu_seconds "$2")" -ge 1 ]
}
stop_at 600 2 acc_runs into_run || bad "precondition missed: 2 runs were not stopped inside their runs (${MISSED:+run $MISSED finished})"
kill -TERM $pid
for p in "${STOPPED[@]}"; do continue_when_pending "$p" 15 60 || bad "the manager did not pass SIGTERM on to run pid $p in 60 s"; done
wait_exit $pid 300
rc=$?
[ $rc -eq 130 ] && ok "SIGTERM: exit 130" || bad "SIGTERM: rc $rc $(tail -2 "$T/b1.err")"
n_ckpt=$(ls "$T"/b/runs/*/checkpoint.h5 2>/dev/null | wc -l)
[ "$n_ckpt" -eq 2 ] && ok "both interrupted runs left checkpoints" || bad "$n_ckpt checkpoints after SIGTERM (2 runs were going)"
"$WETDEM" bench accuracy "$T/acc.toml" -o "$T/b" >"$T/b2.out" 2>"$T/b2.err"
rc=$?
[ $rc -eq 0 ] && ok "resumed campaign finished" || bad "resume: rc $rc $(tail -3 "$T/b2.err")"
# Wall times differ; every physics column must not.
physics=1,2
for m in A_over_A0 band_phi band_centre_dp band_width_dp heave_dp heap_dp bo_c; do
  physics="$physics,$(col "$T/a/accuracy.csv" "$m"),$(col "$T/a/accuracy.csv" "${m}_error")"
done
if diff <(cut -d, -f"$physics" "$T/a/accuracy.csv") <(cut -d, -f"$physics" "$T/b/accuracy.csv") >/dev/null; then
  ok "resumed table = uninterrupted table (A/A0, band phi, centre, width, heave, heap, Bo_c and their errors)"
else
  bad "resumed table differs: $(diff <(cut -d, -f"$physics" "$T/a/accuracy.csv") <(cut -d, -f"$physics" "$T/b/accuracy.csv"))"
fi

# Again: nothing rerun.
before=$(stat -c %Y "$T"/a/runs/*/run.h5 | sort | md5sum)
"$WETDEM" bench accuracy "$T/acc.toml" -o "$T/a" >"$T/c.out" 2>"$T/c.err"
after=$(stat -c %Y "$T"/a/runs/*/run.h5 | sort | md5sum)
grep -q "4 runs, 0 to do" "$T/c.err" && [ "$before" = "$after" ] && ok "a finished campaign reruns nothing" ||
  bad "rerun: $(head -2 "$T/c.err")"

# Replicas: the same file with two; replica 0 is the campaign above, run for run.
sed 's/^jobs = 2$/jobs = 2\nreplicas = 2/' "$T/acc.toml" >"$T/acc2.toml"
"$WETDEM" bench accuracy "$T/acc2.toml" -o "$T/p" --plan >"$T/p.out" 2>"$T/p.err"
rc=$?
[ $rc -eq 0 ] && grep -q "^8 runs (4 variants x 2 replicas), 0 done" "$T/p.out" && [ ! -e "$T/p" ] &&
  [ "$(grep -c -E '^skin .* 1 +2 [0-9a-f]{16} to do$' "$T/p.out")" -eq 1 ] &&
  ok "--plan: 8 runs, replica 1 on seed 2, nothing written" || bad "--plan: rc $rc $(cat "$T/p.out" "$T/p.err")"
"$WETDEM" bench accuracy "$T/acc2.toml" -o "$T/a" --table-only >"$T/t.out" 2>"$T/t.err"
rc=$?
[ $rc -eq 0 ] && grep -q "(4 of 8 runs)" "$T/t.out" && grep -q "no replicas" "$T/t.out" &&
  ok "--table-only with replicas = 2: the 4 finished runs are replica 0" || bad "--table-only: rc $rc $(cat "$T/t.out" "$T/t.err")"

# Bad input.
printf '[accuracy]\nscene = "%s/configs/ci.toml"\n[[knob]]\nname = "x"\nkye = "simulation.dt"\nvalues = [1e-6]\n' "$SRC" >"$T/bad.toml"
"$WETDEM" bench accuracy "$T/bad.toml" -o "$T/bad" >"$T/bad.out" 2>"$T/bad.err"
rc=$?
[ $rc -eq 2 ] && grep -q "bad.toml:5:1: knob.kye: unknown key" "$T/bad.err" && [ ! -e "$T/bad" ] &&
  ok "bad file: exit 2, $(cat "$T/bad.err")" || bad "bad file: rc $rc $(cat "$T/bad.err")"

[ $fails -eq 0 ] && echo "all ok" || echo "$fails failed"
exit $((fails > 0))
