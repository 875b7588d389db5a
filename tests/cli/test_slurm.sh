#!/usr/bin/env bash
# The Slurm backend against a real Slurm: a single-node cluster on localhost (munged, slurmctld,
# slurmd as root, no systemd, state in a temporary directory, ports that are free), brought up as
# ../shared/slurm/local_cluster.sh does. Debian's munge and Slurm packages are installed if missing;
# without root or packages the test is skipped (exit 77) saying why.
#  - `study submit --dry-run` writes the script and the task list, submits nothing, changes no state;
#  - the CI study (configs/studies/ci.toml) submitted as a job array of 4 tasks, 2 at once: the
#    waiting tasks show as queued; each of the two running runs is stopped (SIGSTOP) as soon as it
#    has written a checkpoint during shear, so that neither can finish first whatever the load on
#    the machine (tests/cli/proc_common.sh); then one array task is cancelled with scancel
#    (SIGTERM: the run checkpoints and stops) and the other's processes killed outright with
#    SIGKILL, as a node failure would;
#  - submitting again while the other two run submits only the two interrupted runs; they resume
#    from their checkpoints; a third submission finds nothing to submit;
#  - every run finished exactly once (one "done" attempt, one run.h5), and the results and the
#    run files' series and fields are those of the local backend, bit for bit.
# The daemons, and every process of the cluster, are stopped by pid whatever happens.
# Usage: test_slurm.sh WETDEM SOURCE_DIR
set -u
WETDEM=$(readlink -f "$1")
SRC=$2
source "$(dirname "$0")/proc_common.sh"
STUDY=$SRC/configs/studies/ci.toml
T=$(mktemp -d /tmp/wetdem_slurm.XXXXXX)
chmod 0755 "$T"  # munged runs as the munge user and must reach its socket below
fails=0
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }
say() { printf '[%3d s] %s\n' "$SECONDS" "$*"; }
skip() {
  echo "SKIP: $*"
  exit 77
}

D=$T/cluster
export SLURM_CONF=$D/etc/slurm.conf
MUNGE_SOCK=$D/munge/munge.socket.2
declare -a DAEMON_PIDS=()

# Every process of this cluster: the daemons, slurmstepd and the jobs all carry SLURM_CONF in
# their environment, and the runs have $T in their command lines.
cluster_pids() {
  local p env cmd
  for p in /proc/[0-9]*; do
    p=${p#/proc/}
    [ "$p" = $$ ] || [ "$p" = "$BASHPID" ] && continue
    { env=$(tr '\0' '\n' <"/proc/$p/environ") && cmd=$(tr '\0' ' ' <"/proc/$p/cmdline"); } 2>/dev/null || continue
    if grep -qxF "SLURM_CONF=$SLURM_CONF" <<<"$env" || grep -qF "$T/" <<<"$cmd"; then echo "$p"; fi
  done
}
stop_pid() {  # TERM (and CONT, for a run the test stopped), up to 10 s, then KILL
  local p=$1
  kill -0 "$p" 2>/dev/null || return 0
  kill -TERM "$p" 2>/dev/null
  kill -CONT "$p" 2>/dev/null
  for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || return 0; sleep 0.2; done
  kill -KILL "$p" 2>/dev/null
}
cleanup() {
  set +e
  trap - EXIT INT TERM
  if [ ${#DAEMON_PIDS[@]} -gt 0 ]; then
    # The jobs first, so that no slurmstepd outlives slurmd (KillWait is 20 s).
    local jobs
    jobs=$(timeout 10 squeue -h -o %A 2>/dev/null | sort -u)
    [ -n "$jobs" ] && timeout 10 scancel $jobs 2>/dev/null
    for _ in $(seq 200); do [ -z "$(timeout 10 squeue -h 2>/dev/null)" ] && break; sleep 0.2; done
    local i
    for ((i = ${#DAEMON_PIDS[@]} - 1; i >= 0; i--)); do stop_pid "${DAEMON_PIDS[$i]}"; done
  fi
  local p left
  left=$(cluster_pids)
  for p in $left; do stop_pid "$p"; done
  [ -n "$left" ] && echo "cleanup: stopped leftover processes $left"
  rm -rf "$T"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# --- Slurm and munge, installed if missing -----------------------------------------------------
[ "$(id -u)" -eq 0 ] || skip "needs root to run munged, slurmctld and slurmd"
pkgs=(munge slurmctld slurmd slurm-client)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  say "installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  APT=(apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends)
  if ! "${APT[@]}" "${missing[@]}" >"$T/apt.log" 2>&1; then
    apt-get -o DPkg::Lock::Timeout=600 update -qq >>"$T/apt.log" 2>&1
    "${APT[@]}" "${missing[@]}" >>"$T/apt.log" 2>&1 ||
      skip "cannot install ${missing[*]} (apt-get: $(tail -2 "$T/apt.log" | tr '\n' ' '))"
  fi
  say "installed"
fi
for c in munged mungekey slurmctld slurmd sbatch squeue scancel scontrol sinfo; do
  command -v "$c" >/dev/null || skip "$c not found after installing ${pkgs[*]}"
done

# --- a single-node cluster -------------------------------------------------------------------
port_free() { ! (echo >"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
ctld_port=""
for p in $(seq 16817 2 16899); do
  if port_free "$p" && port_free $((p + 1)); then ctld_port=$p; break; fi
done
[ -n "$ctld_port" ] || skip "no free pair of ports in 16817-16900"
NODE=$(hostname -s)
mkdir -p "$D/etc" "$D/spool/ctld" "$D/spool/d" "$D/log" "$D/run" "$D/munge"
chmod 0755 "$D"
chown munge:munge "$D/munge"
chmod 0700 "$D/munge"
mungekey --create --keyfile="$D/munge/munge.key" --force
chown munge:munge "$D/munge/munge.key"
chmod 0400 "$D/munge/munge.key"
chmod 0711 "$D/munge"  # the Slurm daemons and commands reach the socket
hw=$(slurmd -C | head -1 | sed -E 's/^NodeName=[^ ]+ //')
cpus=$(echo "$hw" | grep -oE 'CPUs=[0-9]+' | cut -d= -f2)
cat >"$SLURM_CONF" <<EOF
ClusterName=wetdemtest
SlurmctldHost=$NODE
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$MUNGE_SOCK
StateSaveLocation=$D/spool/ctld
SlurmdSpoolDir=$D/spool/d
SlurmctldPidFile=$D/run/slurmctld.pid
SlurmdPidFile=$D/run/slurmd.pid
SlurmctldLogFile=$D/log/slurmctld.log
SlurmdLogFile=$D/log/slurmd.log
SlurmctldPort=$ctld_port
SlurmdPort=$((ctld_port + 1))
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
KillWait=20
MinJobAge=300
NodeName=$NODE NodeAddr=127.0.0.1 $hw State=UNKNOWN
PartitionName=debug Nodes=$NODE Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
pid_of() {  # the pid a daemon wrote to its pid file, once it is there
  wait_for 30 test -s "$1" && cat "$1"
}
t_cluster=$SECONDS
runuser -u munge -- /usr/sbin/munged --socket="$MUNGE_SOCK" --key-file="$D/munge/munge.key" \
  --pid-file="$D/munge/munged.pid" --log-file="$D/munge/munged.log" --seed-file="$D/munge/munged.seed" ||
  skip "munged does not start: $(tail -2 "$D/munge/munged.log" 2>/dev/null)"
DAEMON_PIDS+=("$(pid_of "$D/munge/munged.pid")")
wait_for 30 bash -c "munge -S '$MUNGE_SOCK' -n | unmunge -S '$MUNGE_SOCK'" || skip "munge does not answer"
slurmctld -f "$SLURM_CONF" || skip "slurmctld does not start: $(tail -3 "$D/log/slurmctld.log")"
DAEMON_PIDS+=("$(pid_of "$D/run/slurmctld.pid")")
wait_for 60 scontrol ping || skip "slurmctld does not answer: $(tail -3 "$D/log/slurmctld.log")"
slurmd -f "$SLURM_CONF" || skip "slurmd does not start: $(tail -3 "$D/log/slurmd.log")"
DAEMON_PIDS+=("$(pid_of "$D/run/slurmd.pid")")
node_up() { sinfo -h -N -o '%t' | grep -qE '^(idle|mix|alloc)'; }
if ! wait_for 60 node_up; then
  scontrol update nodename="$NODE" state=resume >/dev/null 2>&1
  wait_for 30 node_up || skip "the node does not come up: $(sinfo -h -N 2>&1)"
fi
say "cluster up in $((SECONDS - t_cluster)) s: node $NODE, $cpus CPUs, slurmctld port $ctld_port (pids ${DAEMON_PIDS[*]})"

# --- helpers as in test_study.sh --------------------------------------------------------------
fingerprint() {
  local h5=$1
  for d in $("$WETDEM" export "$h5" | grep -E '^/(series|surface|fields|stationarity)'); do
    echo "$d"
    "$WETDEM" export "$h5" "$d"
  done
}
physics_results() {
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) keep[i] = ($i !~ /wall_seconds|particle_steps_per_second/) }
           { line = ""; for (i = 1; i <= NF; i++) if (keep[i]) line = line $i ","; print line }' "$1"
}
status_of() {  # the status column of run $2 in study dir $1
  "$WETDEM" study status "$1" | awk -v id="$2" '$1 == id { print $6 }'
}
queue_empty() { [ -z "$(squeue -h -j "$1" 2>/dev/null)" ]; }

# --- the reference: the local backend ---------------------------------------------------------
t0=$SECONDS
"$WETDEM" study run "$STUDY" --dir "$T/ref" --jobs 2 --quiet >"$T/ref.log" 2>&1 || bad "local campaign failed: $(tail -3 "$T/ref.log")"
"$WETDEM" study results "$T/ref" >"$T/ref.csv"
n_runs=$(($(wc -l <"$T/ref.csv") - 1))
say "local backend: $n_runs runs in $((SECONDS - t0)) s"

# --- dry run ---------------------------------------------------------------------------------
SL=$T/sl
script=$("$WETDEM" study submit "$STUDY" --backend slurm --dir "$SL" --max-parallel 2 --checkpoint-every 1 \
  --time 00:20:00 --dry-run 2>"$T/dry.err")
rc=$?
[ $rc -eq 0 ] && [ -f "$script" ] && grep -q '^#SBATCH --array=0-3%2$' "$script" &&
  grep -q '^#SBATCH --signal=B:TERM@' "$script" && grep -q '^#SBATCH --time=00:20:00$' "$script" &&
  ok "dry run: script $(basename "$script") written, an array of 4 tasks, 2 at once" ||
  bad "dry run: rc $rc, $(cat "$T/dry.err"), $(cat "$script" 2>/dev/null)"
[ -z "$(squeue -h 2>/dev/null)" ] && ok "dry run: nothing submitted" || bad "dry run submitted: $(squeue)"
"$WETDEM" study status "$SL" >"$T/dry_status.txt"
[ "$(awk '$6 == "pending"' "$T/dry_status.txt" | wc -l)" -eq "$n_runs" ] && ! grep -q Slurm "$T/dry_status.txt" &&
  ok "dry run: every run pending, no Slurm job recorded" || bad "dry run changed states: $(cat "$T/dry_status.txt")"

# --- submitted; one task cancelled, one killed midway ---------------------------------------------
t0=$SECONDS
job=$("$WETDEM" study submit "$STUDY" --backend slurm --dir "$SL" --max-parallel 2 --checkpoint-every 1 \
  --time 00:20:00 2>"$T/submit1.err")
rc=$?
[ $rc -eq 0 ] && [[ $job =~ ^[0-9]+$ ]] && ok "submitted: job $job" || {
  bad "submit: rc $rc, '$job', $(cat "$T/submit1.err")"
  exit 1
}
tasks1=$(ls -t "$SL"/slurm/*.tasks | head -1)
id0=$(awk '$1 == 0 { print $2 }' "$tasks1")
id1=$(awk '$1 == 1 { print $2 }' "$tasks1")
id3=$(awk '$1 == 3 { print $2 }' "$tasks1")
# Tasks 2 and 3 wait behind the throttle (2 at once, and 2 CPUs).
queued3() { [ "$(status_of "$SL" "$id3")" = queued ]; }
wait_for 120 queued3
"$WETDEM" study status "$SL" | grep "^$id3" | grep -q "queued .*Slurm ${job}_3 PENDING" &&
  ok "status: a waiting array task's run shows as queued (squeue)" || bad "status while queued: $("$WETDEM" study status "$SL")"
# Each running run stopped (SIGSTOP) as soon as it has a checkpoint during shear: whichever gets
# there first waits for the other, and neither can finish in the meantime.
worker_status() { mapfile -t WS 2>/dev/null <"$SL/runs/$1/worker.status"; }  # its lines in WS
task_runs() {  # "PID RUN_ID" of the running attempts of tasks 0 and 1
  local r l
  for r in "$id0" "$id1"; do
    worker_status "$r" || continue
    for l in "${WS[@]}"; do
      [[ $l == "attempt "*" outcome=running "* && $l =~ \ pid=([0-9]+)\  ]] && echo "${BASH_REMATCH[1]} $r"
    done
  done
}
shear_checkpointed() {  # run $1 (pid $2) wrote a checkpoint during shear; 2: it ended without
  local l sheared=0 running=0
  worker_status "$1" || return 1
  for l in "${WS[@]}"; do
    [[ $l == "checkpoint phase=shear "* ]] && sheared=1
    [[ $l == "attempt "*" outcome=running "* ]] && running=1
  done
  [ $running = 1 ] && kill -0 "$2" 2>/dev/null || return 2
  [ $sheared = 1 ]
}
stop_at 600 2 task_runs shear_checkpointed
case $? in
  0) say "runs $id0 and $id1 stopped (SIGSTOP) at checkpoints during shear (pids ${STOPPED[$id0]} ${STOPPED[$id1]})" ;;
  2) bad "precondition missed: run $MISSED ended before it could be stopped at a shear checkpoint: $(cat "$SL/runs/$MISSED/worker.status")" ;;
  *) bad "no shear checkpoint of both $id0 and $id1 in 600 s: $(cat "$SL/runs/$id0/worker.status" "$SL/runs/$id1/worker.status")" ;;
esac
run0=${STOPPED[$id0]:-}
run1=${STOPPED[$id1]:-}
"$WETDEM" study status "$SL" | grep "^$id0" | grep -q " running .*checkpoint: shear.*Slurm ${job}_0 RUNNING" &&
  ok "status: a running array task's run shows as running, with its checkpoint" ||
  bad "status while running: $("$WETDEM" study status "$SL")"
# Task 1's worker and its run vanish without a word, as on a node that fails (scancel -s KILL
# would send SIGTERM first, like scancel).
worker1=$(awk '{ print $4 }' "/proc/$run1/stat" 2>/dev/null)
if [ -n "$run1" ] && [ -n "$worker1" ] && tr '\0' ' ' <"/proc/$worker1/cmdline" 2>/dev/null | grep -q "study worker"; then
  kill -KILL "$worker1" "$run1"
else
  bad "task 1: no worker and run to kill (run pid '$run1', its parent '$worker1')"
fi
# SIGTERM: checkpoint and stop. scancel sends SIGCONT first, then SIGTERM; the run is continued
# here too once its SIGTERM is pending, should that SIGCONT not come.
scancel "${job}_0"
[ -n "$run0" ] && { continue_when_pending "$run0" 15 60 || bad "run $id0 (pid $run0): no SIGTERM pending 60 s after scancel"; }
say "cancelled ${job}_0 (SIGTERM) and killed ${job}_1's worker $worker1 and run $run1 (SIGKILL) during shear"
interrupted0() { grep -q "outcome=interrupted" "$SL/runs/$id0/worker.status"; }
wait_for 120 interrupted0
grep -q "outcome=interrupted .* exit=130 .*message=stopped by a signal" "$SL/runs/$id0/worker.status" &&
  ok "scancel: the worker passed SIGTERM on, the run stopped with exit 130 after its checkpoint" ||
  bad "scancel: $(cat "$SL/runs/$id0/worker.status")"
grep -q "signal 15: run $id0 stops" "$SL/slurm/${job}_0.out" && ok "scancel: the worker says so in ${job}_0.out" ||
  bad "${job}_0.out: $(cat "$SL/slurm/${job}_0.out")"
[ -f "$SL/runs/$id0/checkpoint.h5" ] && [ -f "$SL/runs/$id1/checkpoint.h5" ] && [ ! -f "$SL/runs/$id0/run.h5" ] &&
  ok "both runs left checkpoints and no run file" || bad "after the kills: $(ls "$SL/runs/$id0" "$SL/runs/$id1")"
wait_for 120 queue_empty "${job}_1" && grep -q "outcome=running" "$SL/runs/$id1/worker.status" &&
  ok "the killed task is gone from the queue, its worker.status still says running" ||
  bad "the killed task: $(squeue -h -j "${job}_1") $(cat "$SL/runs/$id1/worker.status")"

# --- resubmitted: only the interrupted runs -----------------------------------------------------
job2=$("$WETDEM" study submit "$STUDY" --backend slurm --dir "$SL" --max-parallel 2 --checkpoint-every 1 \
  --time 00:20:00 2>"$T/submit2.err")
rc=$?
tasks2=$(ls -t "$SL"/slurm/*.tasks | head -1)
resub=$(awk '!/^#/ { for (i = 2; i <= NF; i++) print $i }' "$tasks2" | sort | tr '\n' ' ')
want=$(printf '%s\n' "$id0" "$id1" | sort | tr '\n' ' ')
[ $rc -eq 0 ] && [[ $job2 =~ ^[0-9]+$ ]] && [ "$resub" = "$want" ] &&
  ok "resubmitted as job $job2: only the 2 interrupted runs ($(cat "$T/submit2.err" | grep -o '[0-9]* queued or running'))" ||
  bad "resubmit: rc $rc, job '$job2', runs '$resub' (want '$want'): $(cat "$T/submit2.err")"
"$WETDEM" study status "$SL" | grep "^$id1" | grep -qE " (queued|running|interrupted) " &&
  ok "status: the killed run is not shown as running by a dead worker" || bad "status of the killed run: $("$WETDEM" study status "$SL" | grep "^$id1")"
wait_for 600 queue_empty "$job,$job2" || bad "jobs $job, $job2 not finished in 600 s: $(squeue)"
say "both jobs finished, $((SECONDS - t0)) s after the first submission"

# --- collected: each run done once, with the local backend's results -------------------------------
"$WETDEM" study collect "$SL" >"$T/collect.txt" 2>&1 || bad "collect failed: $(cat "$T/collect.txt")"
say "$(cat "$T/collect.txt")"
"$WETDEM" study status "$SL" >"$T/status.txt"
[ "$(awk '$6 == "done"' "$T/status.txt" | wc -l)" -eq "$n_runs" ] && ok "all $n_runs runs done" || bad "status: $(cat "$T/status.txt")"
attempts_ok=1
for d in "$SL"/runs/*/; do
  r=$(basename "$d")
  n_done=$(grep -c "outcome=done" "$d/worker.status")
  [ "$n_done" -eq 1 ] || { attempts_ok=0; bad "run $r done $n_done times: $(cat "$d/worker.status")"; }
  want_attempts=1
  [ "$r" = "$id0" ] || [ "$r" = "$id1" ] && want_attempts=2
  got=$(awk -v id="$r" '$1 == id { print $10 }' "$T/status.txt")
  [ "$got" = "$want_attempts" ] || { attempts_ok=0; bad "run $r: $got attempts in the catalogue, not $want_attempts"; }
  [ -f "$d/run.h5" ] && [ ! -f "$d/checkpoint.h5" ] || { attempts_ok=0; bad "run $r: $(ls "$d")"; }
done
[ $attempts_ok -eq 1 ] && ok "every run finished exactly once (one done attempt each; the interrupted ones 2 attempts, the others 1)"
grep -q "outcome=interrupted .*message=the process running it disappeared" "$SL/runs/$id1/worker.status" &&
  ok "the killed task's attempt is recorded as interrupted (its worker disappeared)" || bad "killed attempt: $(cat "$SL/runs/$id1/worker.status")"
resumed=1
for r in "$id0" "$id1"; do
  grep -E "^attempt n=2 outcome=done .*job=${job2}_" "$SL/runs/$r/worker.status" | grep -qvE "resumed_from=-1 " &&
    grep -q "resuming from .*: shear at" "$SL/runs/$r/log.txt" ||
    { resumed=0; bad "run $r did not resume from its shear checkpoint: $(cat "$SL/runs/$r/worker.status")"; }
done
[ $resumed -eq 1 ] && ok "the interrupted runs resumed from their shear checkpoints in job $job2"
"$WETDEM" study results "$SL" >"$T/sl.csv"
if cmp -s <(physics_results "$T/ref.csv") <(physics_results "$T/sl.csv"); then
  ok "results identical to the local backend's"
else
  bad "results differ: $(diff <(physics_results "$T/ref.csv") <(physics_results "$T/sl.csv"))"
fi
same=1
for d in "$T"/ref/runs/*/; do
  r=$(basename "$d")
  cmp -s <(fingerprint "$T/ref/runs/$r/run.h5") <(fingerprint "$SL/runs/$r/run.h5") || { same=0; bad "run $r differs from the local backend's"; }
done
[ $same -eq 1 ] && ok "every run file's series and fields are bit-identical to the local backend's"

# --- a third submission: nothing left ------------------------------------------------------------
n_scripts=$(ls "$SL"/slurm/*.sbatch | wc -l)
out=$("$WETDEM" study submit "$STUDY" --backend slurm --dir "$SL" 2>&1)
rc=$?
[ $rc -eq 0 ] && echo "$out" | grep -q "nothing to submit" && [ "$(ls "$SL"/slurm/*.sbatch | wc -l)" -eq "$n_scripts" ] &&
  ok "submitting the finished study submits nothing: $out" || bad "third submit: rc $rc: $out"

say "slurm tests: $fails failed"
[ $fails -eq 0 ]
