# shellcheck shell=bash
# Shared by the tests that stop, kill or signal a process at a moment of its life (sourced):
# test_study.sh, test_accuracy.sh, test_cli.sh, test_slurm.sh and the test_storage_*.sh tests.
# Such a test reaches the moment by construction, never by racing the clock: it waits for the
# state the moment is defined by (a file, a line, a catalogue row, a signal handler in place),
# SIGSTOPs the process at once, checks the state again while the process is stopped, and only
# then kills, signals or fills the disk under it, continuing it afterwards where that is needed.
# A state that can no longer come (the run finished first) is a failure that says so. Every wait
# has a generous limit: a fail-safe against a hang, not the mechanism. The limits the tests give
# are for a quiet machine; every wait here multiplies them by WETDEM_TEST_WAIT_SCALE (default 4), so
# that a machine kept busy by other work only makes the tests slower, never fails them.
WAIT_SCALE=${WETDEM_TEST_WAIT_SCALE:-4}

# Waits up to $1 seconds (times WAIT_SCALE) for the command after it to succeed (its output
# discarded), polling every 0.05 s.
wait_for() {
  local _wf_end=$((SECONDS + $1 * WAIT_SCALE))
  shift
  while :; do
    "$@" >/dev/null 2>&1 && return 0
    [ $SECONDS -ge $_wf_end ] && return 1
    sleep 0.05
  done
}

# The state letter of process $1 (R, S, D, T for stopped, Z for exited but not reaped), or
# nothing when there is no such process.
proc_state() {
  local _ps_s
  { read -r _ps_s <"/proc/$1/stat"; } 2>/dev/null || return 0
  _ps_s=${_ps_s##*) }
  echo "${_ps_s%% *}"
}
is_stopped() { [ "$(proc_state "$1")" = T ]; }
has_exited() { case "$(proc_state "$1")" in Z | "") return 0 ;; *) return 1 ;; esac; }
# The signal mask line $2 (SigCgt, SigPnd, ShdPnd, ...) of process $1 has signal $3 (a number).
signal_in_mask() {
  local _sm_l _sm_m=""
  while read -r _sm_l; do
    [[ $_sm_l == "$2:"* ]] && _sm_m=${_sm_l#*:} && break
  done <"/proc/$1/status" 2>/dev/null
  _sm_m=${_sm_m//[[:space:]]/}
  [ -n "$_sm_m" ] && (((0x$_sm_m >> ($3 - 1)) & 1))
}
# Process $1 has a handler for signal $2: `wetdem run` installs its SIGTERM handler just before
# its first step, so a run that catches SIGTERM is inside its run and checkpoints on SIGTERM.
# (Of a process started with `&`, $! is at first a copy of the shell, with the shell's handlers,
# until it execs the program: see runs_program.)
catches() { signal_in_mask "$1" SigCgt "$2"; }
# Process $1 is running program $2 (an absolute path): it has exec'd it.
runs_program() { [ "$(readlink "/proc/$1/exe" 2>/dev/null)" = "$2" ]; }
# Signal $2 was sent to process $1 and waits for it (a stopped process holds it until SIGCONT).
signal_pending() { signal_in_mask "$1" ShdPnd "$2" || signal_in_mask "$1" SigPnd "$2"; }
# CPU seconds (user + system, whole seconds) process $1 has used: its own progress, whatever
# the load on the machine.
CLK_TCK=$(getconf CLK_TCK)
cpu_seconds() {
  local _cs_s _cs_f
  { read -r _cs_s <"/proc/$1/stat"; } 2>/dev/null || { echo 0; return; }
  _cs_s=${_cs_s##*) }
  read -r -a _cs_f <<<"$_cs_s"
  echo $(((_cs_f[11] + _cs_f[12]) / CLK_TCK))
}
# File $1 has a line with the text $2.
log_has() { grep -qF -- "$2" "$1" 2>/dev/null; }
# The log $1 of a run of a cell says its deposition ended: it shears (or has sheared). (Not the
# progress lines "wetdem: deposition  34.4% ..." printed every 10 s into a file.)
log_sheared() { grep -qE '^wetdem: deposition (settled|NOT settled|stopped)' "$1" 2>/dev/null; }  # the deposition's end line (cli/run_command.cpp)

# stop_at LIMIT N LIST COND: SIGSTOPs processes, each as soon as it reaches a state.
#   LIST      prints "PID NAME" per line for the candidate processes (new ones may appear later);
#   COND NAME PID  returns 0 once that process has reached the state, 1 while not yet, 2 when it
#             never will (it finished first).
# A candidate whose COND holds is stopped and COND checked again while it is stopped: a state
# gone by between the look and the stop (a file renamed away, say) does not count, the process is
# continued and watched again. Returns 0 once N processes are stopped at their states (STOPPED:
# NAME -> PID), 2 as soon as a COND says the state will never come (MISSED: that NAME), 1 after
# LIMIT seconds.
# (Its locals are named so as not to shadow the callers' variables that LIST and COND may read.)
declare -A STOPPED=()
MISSED=""
stop_at() {
  local _sa_end=$((SECONDS + $1 * WAIT_SCALE)) _sa_n=$2 _sa_list=$3 _sa_cond=$4 _sa_pid _sa_name _sa_rc
  STOPPED=()
  MISSED=""
  while :; do
    while read -r _sa_pid _sa_name; do
      [ -n "$_sa_pid" ] && [ -z "${STOPPED[$_sa_name]:-}" ] || continue
      "$_sa_cond" "$_sa_name" "$_sa_pid" </dev/null
      _sa_rc=$?
      if [ $_sa_rc -eq 2 ]; then
        MISSED=$_sa_name
        return 2
      fi
      [ $_sa_rc -eq 0 ] || continue
      kill -STOP "$_sa_pid" 2>/dev/null || continue
      if ! wait_for 30 is_stopped "$_sa_pid"; then
        kill -CONT "$_sa_pid" 2>/dev/null
        continue
      fi
      if "$_sa_cond" "$_sa_name" "$_sa_pid" </dev/null; then
        STOPPED[$_sa_name]=$_sa_pid
      else
        kill -CONT "$_sa_pid" 2>/dev/null
      fi
    done < <("$_sa_list")
    [ ${#STOPPED[@]} -ge "$_sa_n" ] && return 0
    [ $SECONDS -ge $_sa_end ] && return 1
    sleep 0.05
  done
}

# Continues the stopped process $1 once signal $2, sent to it by someone else (a manager passing
# on SIGTERM), is pending at it, so that it meets the signal first thing (or once someone else
# continued it, as scancel does before its SIGTERM); at most $3 seconds of waiting (then it is
# continued all the same and 1 returned).
pending_or_continued() { signal_pending "$1" "$2" || ! is_stopped "$1"; }
continue_when_pending() {
  local _cw_rc=0
  wait_for "$3" pending_or_continued "$1" "$2" || _cw_rc=1
  kill -CONT "$1" 2>/dev/null
  return $_cw_rc
}

# Waits up to $2 seconds for child process $1 to exit (SIGKILL after that) and returns its exit
# status as `wait` does.
wait_exit() {
  wait_for "$2" has_exited "$1" || kill -KILL "$1" 2>/dev/null
  wait "$1"
}

# The `wetdem run` processes of study directory $1: "PID RUN_ID" per line. With $2, the pid of
# their manager, only its children are looked at (cheap enough to poll: no process is started).
run_processes() {
  local _rp_d=$1/runs/ _rp_p _rp_a _rp_kids
  if [ -n "${2:-}" ]; then
    _rp_kids=()
    { read -r -a _rp_kids <"/proc/$2/task/$2/children"; } 2>/dev/null  # one line, no newline
    for _rp_p in "${_rp_kids[@]}"; do
      mapfile -d '' _rp_a <"/proc/$_rp_p/cmdline" 2>/dev/null || continue
      [ "${_rp_a[1]:-}" = run ] && [[ ${_rp_a[2]:-} == "$_rp_d"????????????????/scene.toml ]] &&
        echo "$_rp_p ${_rp_a[2]:${#_rp_d}:16}"
    done
    return 0
  fi
  pgrep -af -- "/runs/[0-9a-f]{16}/scene\.toml" |
    awk -v d="$_rp_d" '{ for (i = 2; i <= NF; i++) if (index($i, d) == 1 && $i ~ /\/scene\.toml$/) {
                       id = substr($i, length(d) + 1, 16); print $1, id; break } }'
}
# No `wetdem run` process of study directory $1 is left.
no_runs_of() { [ -z "$(run_processes "$1")" ]; }
