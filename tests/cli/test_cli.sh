#!/usr/bin/env bash
# The command line end to end: exit codes, messages, files written or not.
# Usage: bash test_cli.sh PATH_TO_WETDEM SOURCE_DIR
set -euo pipefail

if [[ $# -ne 2 ]]; then
  echo "usage: bash $0 PATH_TO_WETDEM SOURCE_DIR" >&2
  exit 2
fi
WETDEM=$(realpath "$1")
SRC=$(realpath "$2")
TMP=$(mktemp -d "${TMPDIR:-/tmp}/wetdem_cli.XXXXXX")
int_pid=""
trap '[[ -n $int_pid ]] && kill -KILL "$int_pid" 2>/dev/null; rm -rf "$TMP"' EXIT
source "$(dirname "$0")/proc_common.sh"  # wait_for, catches, wait_exit
cd "$TMP"

pass=0
fail=0
ok() { pass=$((pass + 1)); echo "ok   $1"; }
bad() {
  fail=$((fail + 1))
  echo "FAIL $1"
  if [[ -n ${2:-} ]]; then printf '%s\n' "$2" | sed 's/^/       /'; fi
}

# Runs wetdem with stdout in $TMP/out and stderr in $TMP/err; prints the exit code.
rc_of() {
  local rc=0
  "$WETDEM" "$@" >"$TMP/out" 2>"$TMP/err" || rc=$?
  echo "$rc"
}
stderr_text() { cat "$TMP/err"; }
lines_of() { wc -l <"$1" | tr -d ' '; }

# ---- help and version ----------------------------------------------------------------------
rc=$(rc_of --help)
if [[ $rc == 0 ]] && grep -q -- 'run' "$TMP/out" && grep -q -- 'export' "$TMP/out" &&
  grep -q -- '--version' "$TMP/out"; then
  ok "--help exits 0 and lists the subcommands"
else
  bad "--help exits 0 and lists the subcommands" "rc=$rc"
fi

rc=$(rc_of run --help)
missing=""
for word in --out --threads --set --quiet SCENE material.NAME.key particle.ID.key wall.INDEX.key; do
  grep -q -- "$word" "$TMP/out" || missing+=" $word"
done
if [[ $rc == 0 && -z $missing ]]; then
  ok "run --help exits 0 and explains every option"
else
  bad "run --help exits 0 and explains every option" "rc=$rc missing:$missing"
fi

rc=$(rc_of export --help)
if [[ $rc == 0 ]] && grep -q DATASET "$TMP/out"; then ok "export --help exits 0"; else bad "export --help exits 0" "rc=$rc"; fi

rc=$(rc_of --version)
version=$(sed -n 's/^project(wetdem VERSION \([0-9.]*\).*/\1/p' "$SRC/CMakeLists.txt")
if [[ $rc == 0 ]] && grep -q "wetdem $version (git " "$TMP/out"; then
  ok "--version prints the version ($version) and the commit"
else
  bad "--version prints the version ($version) and the commit" "rc=$rc out: $(cat "$TMP/out")"
fi

# ---- command-line errors: exit 2 ---------------------------------------------------------
for args in "frobnicate" "" "run" "run scene.toml" "run --out x" "export" "run --bogus a.toml --out x"; do
  # shellcheck disable=SC2086
  rc=$(rc_of $args)
  if [[ $rc == 2 ]]; then ok "'wetdem $args' exits 2"; else bad "'wetdem $args' exits 2" "rc=$rc"; fi
done
rc=$(rc_of frobnicate)
if grep -q "unknown subcommand 'frobnicate'" "$TMP/err" && grep -q "Usage:" "$TMP/err"; then
  ok "an unknown subcommand is named, with the usage"
else
  bad "an unknown subcommand is named, with the usage" "$(stderr_text)"
fi

# ---- a valid two-particle scene ------------------------------------------------------------
# Particle 1 moves towards particle 0; both sit on the floor. 1000 steps, trace every 100.
write_scene() {
  cat >"$1" <<'EOF'
[simulation]
dt = 1e-6
duration = 0.001
gravity = [0, 0, -9.81]

[[material]]
name = "glass"
density = 2000
effective_modulus = 5e6
poisson_ratio = 0.3
damping_an = 5e-6
friction = 0.1
rolling_friction = 0.005
surface_tension = 0.08
contact_angle_deg = 20
bridge_volume = 1e-10

[[particle]]
id = 0
material = "glass"
radius = 0.5e-3
position = [0, 0, 0.5e-3]

[[particle]]
id = 1
material = "glass"
radius = 0.5e-3
position = [1.05e-3, 0, 0.5e-3]
velocity = [-0.1, 0, 0]

[[wall]]
point = [0, 0, 0]
normal = [0, 0, 1]

[[output.trace]]
particle = 0
every = 100
EOF
}
write_scene two.toml
header="t,x,y,z,vx,vy,vz,wx,wy,wz,fx,fy,fz,tx,ty,tz"

rc=$(rc_of run two.toml --out run1)
if [[ $rc == 0 && -f run1/run.h5 && ! -e run1/run.h5.tmp ]]; then
  ok "a valid scene runs and writes run.h5"
else
  bad "a valid scene runs and writes run.h5" "rc=$rc $(stderr_text)"
fi
if [[ $(tail -n 1 "$TMP/err") == *"1000 steps"*"particle-steps/s"* ]]; then
  ok "the run ends with a summary line"
else
  bad "the run ends with a summary line" "$(stderr_text)"
fi

rc=$(rc_of export run1/run.h5 /trace/0)
if [[ $rc == 0 && $(head -n 1 "$TMP/out") == "$header" ]]; then
  ok "export /trace/0 prints the header"
else
  bad "export /trace/0 prints the header" "rc=$rc first line: $(head -n 1 "$TMP/out")"
fi
rows=$(($(lines_of "$TMP/out") - 1))
if [[ $rows == 11 ]]; then ok "the trace has 1000/100 + 1 = 11 rows"; else bad "the trace has 11 rows" "rows=$rows"; fi
if awk -F, 'NR > 1 && NF != 16 { bad = 1 } END { exit bad }' "$TMP/out" &&
  awk -F, 'NR == 2 { exit !($1 == 0 && $2 == 0 && $3 == 0 && $4 == 0.0005) }' "$TMP/out"; then
  ok "trace rows have 16 columns and start at t = 0 at the initial position"
else
  bad "trace rows have 16 columns and start at t = 0 at the initial position" "$(sed -n 2p "$TMP/out")"
fi

rc=$(rc_of export run1/run.h5)
if [[ $rc == 0 ]] && grep -qx /trace/0 "$TMP/out" && grep -qx /scene/text "$TMP/out"; then
  ok "export FILE lists the datasets"
else
  bad "export FILE lists the datasets" "rc=$rc $(cat "$TMP/out")"
fi

rc=$(rc_of export run1/run.h5 /scene/text)
if [[ $rc == 0 ]] && grep -q '^\[simulation\]' "$TMP/out" && grep -q 'glass' "$TMP/out"; then
  ok "export /scene/text prints the scene as run"
else
  bad "export /scene/text prints the scene as run" "rc=$rc"
fi

if command -v h5dump >/dev/null; then
  dump=$(h5dump -A run1/run.h5)
  missing=""
  for attr in wetdem_version git_commit seed threads host start_time end_time scene_file command_line \
    stability_bound t_c_min characteristic_speed dt steps damping_an.glass \
    wall_seconds particle_steps_per_second particles columns; do
    grep -q "ATTRIBUTE \"$attr\"" <<<"$dump" || missing+=" $attr"
  done
  steps=$(h5dump -a /scene/derived/steps run1/run.h5 | sed -n 's/^ *(0): //p')
  if [[ -z $missing && $steps == 1000 ]]; then
    ok "run.h5 carries provenance, derived and stats attributes"
  else
    bad "run.h5 carries provenance, derived and stats attributes" "missing:$missing steps=$steps"
  fi
else
  echo "skip provenance attributes (no h5dump)"
fi

# --set changes the run; several --set before the positional SCENE.
rc=$(rc_of run --set simulation.duration=0.002 --set material.glass.friction=0.2 two.toml --out run2 --quiet)
rc2=$(rc_of export run2/run.h5 /trace/0)
rows=$(($(lines_of "$TMP/out") - 1))
if [[ $rc == 0 && $rc2 == 0 && $rows == 21 ]]; then
  ok "--set simulation.duration=0.002 gives 21 trace rows"
else
  bad "--set simulation.duration=0.002 gives 21 trace rows" "rc=$rc rows=$rows"
fi
rc=$(rc_of export run2/run.h5 /scene/text)
if grep -q 'duration = 0.002' "$TMP/out"; then ok "/scene/text records the --set values"; else bad "/scene/text records the --set values"; fi

rc=$(rc_of run two.toml --out run3 --quiet --threads 2)
if [[ $rc == 0 && -f run3/run.h5 && ! -s $TMP/err ]]; then
  ok "--threads 2 --quiet runs silently"
else
  bad "--threads 2 --quiet runs silently" "rc=$rc $(stderr_text)"
fi

# ---- bad scenes: exit 2, one line naming file:line:, nothing created ------------------------
# expect_bad NAME SCENE LOCATION [wetdem run options...]
expect_bad() {
  local name=$1 scene=$2 where=$3
  shift 3
  local dir="$TMP/out_$name"
  local rc
  rc=$(rc_of run "$scene" --out "$dir" "$@")
  local n
  n=$(lines_of "$TMP/err")
  local msg
  msg=$(stderr_text)
  if [[ $rc == 2 && $n == 1 && $msg == "wetdem: "*"$where"* && ! -e $dir ]]; then
    ok "$name: exit 2, one line at $where, no DIR"
  else
    bad "$name: exit 2, one line at $where, no DIR" "rc=$rc lines=$n dir=$([[ -e $dir ]] && echo exists || echo absent)
$msg"
  fi
}
# variant NAME SED_EXPR: two.toml edited; prints the file name.
variant() {
  sed "$2" two.toml >"bad_$1.toml"
  echo "bad_$1.toml"
}
line_of() { grep -n -- "$2" "$1" | head -n 1 | cut -d: -f1; }
# Line of the N-th match.
nth_line_of() { grep -n -- "$2" "$1" | sed -n "$3p" | cut -d: -f1; }

f=$(variant unknown_key '/^radius = 0.5e-3/{n;s/^position/colour = "red"\nposition/}')
expect_bad unknown_key "$f" "$f:$(line_of "$f" colour):"

f=$(variant negative_radius '0,/^radius = 0.5e-3/s//radius = -0.5e-3/')
expect_bad negative_radius "$f" "$f:$(line_of "$f" 'radius = -'):"

f=$(variant unknown_material '0,/^material = "glass"/s//material = "steel"/')
expect_bad unknown_material "$f" "$f:$(line_of "$f" steel):"

f=$(variant duplicate_id 's/^id = 1$/id = 0/')
expect_bad duplicate_id "$f" "$f:$(nth_line_of "$f" '^id = 0' 2):"

f=$(variant zero_normal 's/^normal = \[0, 0, 1\]/normal = [0, 0, 0]/')
expect_bad zero_normal "$f" "$f:$(line_of "$f" 'normal = \[0, 0, 0\]'):"

f=$(variant dt_above_bound 's/^dt = 1e-6/dt = 1e-4/')
expect_bad dt_above_bound "$f" "$f:$(line_of "$f" 'dt = 1e-4'):"
if grep -q "time-step limit" "$TMP/err"; then ok "dt above the limit names the limit"; else bad "dt above the limit names the limit" "$(stderr_text)"; fi

f=$(variant syntax 's/^duration = 0.001/duration = = 0.001/')
expect_bad toml_syntax "$f" "$f:$(line_of "$f" 'duration = ='):"

f=$(variant unknown_trace 's/^particle = 0$/particle = 42/')
expect_bad unknown_trace_particle "$f" "$f:$(line_of "$f" 'particle = 42'):"

expect_bad set_unknown_key two.toml "--set" --set simulation.dtt=1e-7
expect_bad set_unknown_material two.toml "--set" --set material.steel.density=1
expect_bad set_bad_form two.toml "--set" --set simulation.duration
expect_bad set_dt_above_limit two.toml "time-step limit" --set simulation.dt=1e-4
expect_bad missing_scene no_such_scene.toml "no_such_scene.toml"

# ---- a runtime error after validation: exit 1, no run.h5 ------------------------------------
touch plain_file
rc=$(rc_of run two.toml --out plain_file/sub --quiet)
if [[ $rc == 1 && $(stderr_text) == "wetdem: error: "* && ! -e plain_file/sub ]]; then
  ok "an unwritable DIR is a runtime error (exit 1)"
else
  bad "an unwritable DIR is a runtime error (exit 1)" "rc=$rc $(stderr_text)"
fi

# ---- interrupted: no run.h5 and no temporary left -------------------------------------------
# SIGTERM once the run is inside its run (its SIGTERM handler is in place), not after a guessed
# delay; it has 1000 s of work, so it is still running.
rc=0
"$WETDEM" run two.toml --out run_int --quiet --set simulation.duration=1000 >/dev/null 2>"$TMP/err" &
int_pid=$!
in_run() { runs_program "$int_pid" "$WETDEM" && catches "$int_pid" 15; }
if wait_for 120 in_run; then
  kill -TERM "$int_pid"
else
  echo "the run did not install its SIGTERM handler in 120 s" >>"$TMP/err"
fi
wait_exit "$int_pid" 120 || rc=$?
int_pid=""
if [[ $rc == 130 && ! -e run_int/run.h5 && ! -e run_int/run.h5.tmp ]] &&
  grep -q "interrupted" "$TMP/err"; then
  ok "SIGTERM stops the run and removes the temporary file (exit 130)"
else
  bad "SIGTERM stops the run and removes the temporary file (exit 130)" "rc=$rc $(ls run_int 2>&1) $(stderr_text)"
fi

# ---- export errors ----------------------------------------------------------------------------
rc=$(rc_of export nothing_here.h5 /trace/0)
if [[ $rc == 2 && $(lines_of "$TMP/err") == 1 ]] && grep -q "nothing_here.h5" "$TMP/err"; then
  ok "export of a missing file: exit 2, one line"
else
  bad "export of a missing file: exit 2, one line" "rc=$rc $(stderr_text)"
fi
rc=$(rc_of export run1/run.h5 /trace/9)
if [[ $rc == 2 && $(lines_of "$TMP/err") == 1 ]] && grep -q "run1/run.h5" "$TMP/err" && grep -q "/trace/9" "$TMP/err"; then
  ok "export of a missing dataset: exit 2, one line naming file and dataset"
else
  bad "export of a missing dataset: exit 2, one line naming file and dataset" "rc=$rc $(stderr_text)"
fi

# ---- the example scene -------------------------------------------------------------------------
example="$SRC/configs/example_drop.toml"
rc=$(rc_of run "$example" --out drop --quiet)
rc2=$(rc_of export drop/run.h5 /trace/13)
rows=$(($(lines_of "$TMP/out") - 1))
if [[ $rc == 0 && $rc2 == 0 && $(head -n 1 "$TMP/out") == "$header" && $rows == 2001 ]]; then
  ok "configs/example_drop.toml runs (trace of particle 13: 2001 rows)"
else
  bad "configs/example_drop.toml runs (trace of particle 13: 2001 rows)" "rc=$rc rc2=$rc2 rows=$rows $(stderr_text)"
fi
# The beads end up at rest in the box: the last z of the traced bead within it, its speed small.
if awk -F, 'END { z = $4; v = sqrt($5*$5 + $6*$6 + $7*$7); exit !(z > 0.0004 && z < 0.004 && v < 0.01) }' "$TMP/out"; then
  ok "the example's traced bead has settled in the box"
else
  bad "the example's traced bead has settled in the box" "$(tail -n 1 "$TMP/out")"
fi

# ---- fields of an explicit periodic lattice ---------------------------------------------------
# A simple-cubic lattice (a = 1.2 mm, R = 0.5 mm) at rest in a periodic box of 4^3 cells: with
# cells of one lattice constant every cell holds one sphere, phi = (4/3) pi (0.5/1.2)^3.
{
  printf '[simulation]\ndt = 1e-6\nduration = 1e-4\ngravity = [0, 0, 0]\nperiodic = [true, true, true]\n'
  printf '[domain]\nmin = [0, 0, 0]\nmax = [4.8e-3, 4.8e-3, 4.8e-3]\n'
  printf '[[material]]\nname = "m"\ndensity = 2000\neffective_modulus = 5e6\npoisson_ratio = 0.3\n'
  id=0
  for i in 0 1 2 3; do for j in 0 1 2 3; do for k in 0 1 2 3; do
    printf '[[particle]]\nid = %d\nmaterial = "m"\nradius = 5e-4\nposition = [%s, %s, %s]\n' $id \
      "$(awk -v v=$i 'BEGIN{print (v+0.5)*1.2e-3}')" "$(awk -v v=$j 'BEGIN{print (v+0.5)*1.2e-3}')" \
      "$(awk -v v=$k 'BEGIN{print (v+0.5)*1.2e-3}')"
    id=$((id + 1))
  done; done; done
  printf '[output.fields]\ncell_dp = 1.2\nevery = 2e-5\nwindow = [0, 1e-4]\n'
} >lattice.toml
# The same lattice shifted by half a lattice constant in y and z: every sphere now crosses cell
# edges and a quarter of them the periodic boundary; periodicity keeps phi the same in every cell.
sed -e 's/^position = \[\([^,]*\), \([^,]*\), \([^]]*\)\]/echo "position = [\1, $(awk "BEGIN{print \2+6e-4}"), $(awk "BEGIN{print \3+6e-4}")]"/e' \
  lattice.toml >lattice_shifted.toml
rc=$(rc_of run lattice.toml --out lattice --quiet)
rc2=$(rc_of export lattice/run.h5 /fields/0/phi)
if [[ $rc == 0 && $rc2 == 0 && $(lines_of "$TMP/out") == 5 ]] &&
  awk -F, -v phi=0.3030085507 'NR > 1 { for (j = 1; j <= NF; ++j) if ($j - phi > 1e-8 || phi - $j > 1e-8) bad = 1; n += NF }
                             END { exit bad || n != 16 }' "$TMP/out"; then
  ok "fields of a periodic lattice: phi = 0.3030086 in all 4 x 4 cells"
else
  bad "fields of a periodic lattice: phi = 0.3030086 in all 4 x 4 cells" "rc=$rc rc2=$rc2 $(cat "$TMP/out") $(stderr_text)"
fi
rc=$(rc_of run lattice_shifted.toml --out lattice_shifted --quiet)
rc2=$(rc_of export lattice_shifted/run.h5 /fields/0/phi)
if [[ $rc == 0 && $rc2 == 0 && $(lines_of "$TMP/out") == 5 ]] &&
  awk -F, -v phi=0.3030085507 'NR > 1 { for (j = 1; j <= NF; ++j) if ($j - phi > 1e-8 || phi - $j > 1e-8) bad = 1; n += NF }
                             END { exit bad || n != 16 }' "$TMP/out"; then
  ok "fields across the periodic boundary: the half-shifted lattice gives phi = 0.3030086 in every cell"
else
  bad "fields across the periodic boundary: the half-shifted lattice gives phi = 0.3030086 in every cell" "rc=$rc rc2=$rc2 $(cat "$TMP/out") $(grep position lattice_shifted.toml | head -3)"
fi

# ---- a shear cell: deposition, then shear; bench ----------------------------------------------
ci="$SRC/configs/ci.toml"
rc=$(rc_of run "$ci" --out cell --quiet --set simulation.duration=0.01 --set output.trace.0.particle=200 \
  --set output.trace.0.every=100 2>/dev/null || true)
# ci.toml has no [[output.trace]]: the override must say so (exit 2, nothing written).
if [[ $rc == 2 && ! -e cell ]] && grep -q -- "--set output.trace.0.particle=200" "$TMP/err"; then
  ok "a cell scene: overriding a trace the file lacks is refused, nothing written"
else
  bad "a cell scene: overriding a trace the file lacks is refused, nothing written" "rc=$rc $(stderr_text)"
fi
rc=$(rc_of run "$ci" --out cell --quiet --set simulation.duration=0.01)
if [[ $rc == 0 && -f cell/run.h5 ]]; then
  ok "configs/ci.toml deposits and shears"
else
  bad "configs/ci.toml deposits and shears" "rc=$rc $(stderr_text)"
fi
rc=$(rc_of export cell/run.h5 /series)
if [[ $rc == 0 && $(head -n 1 "$TMP/out") == "t,A_over_A0,A,kinetic_energy,coordination,bridges,wall_force_a,wall_force_b" &&
  $(lines_of "$TMP/out") == 3 ]] && [[ $(sed -n 2p "$TMP/out" | cut -d, -f1-2) == "0,1" ]]; then
  ok "the cell run stores /series (samples at t = 0 and 0.01 s, A/A0 = 1 at the start)"
else
  bad "the cell run stores /series (samples at t = 0 and 0.01 s, A/A0 = 1 at the start)" "rc=$rc $(cat "$TMP/out")"
fi
rc=$(rc_of export cell/run.h5 /surface/y)
if [[ $rc == 0 && $(lines_of "$TMP/out") == 13 ]]; then
  ok "the surface profile has its 12 strips (/surface/y)"
else
  bad "the surface profile has its 12 strips (/surface/y)" "rc=$rc $(cat "$TMP/out")"
fi
rc=$(rc_of run "$ci" --out snap --quiet --set simulation.duration=0.01 --set 'output.snapshots.times=[0.01, 0]')
rc2=$(rc_of export snap/run.h5 /snapshots/1/position)
if [[ $rc == 0 && $rc2 == 0 && $(head -n 1 "$TMP/out") == "x,y,z" ]] &&
  python3 -c 'import sys, xml.dom.minidom as m; d = m.parse(sys.argv[1]); g = d.getElementsByTagName("Grid"); t = [e.getAttribute("Value") for e in d.getElementsByTagName("Time")]; sys.exit(not (len(g) == 3 and t[0] == "0" and abs(float(t[1]) - 0.01) < 1e-5))' snap/run.xdmf; then
  ok "snapshots at t = 0 and 0.01 s, sorted, with a well-formed XDMF descriptor"
else
  bad "snapshots at t = 0 and 0.01 s, sorted, with a well-formed XDMF descriptor" "rc=$rc rc2=$rc2 $(stderr_text)"
fi
rc=$(rc_of run "$ci" --out fields --quiet --set simulation.duration=0.02 --set 'output.fields.window=[0, 0.02]' \
  --set output.fields.every=0.005)
rc2=$(rc_of export fields/run.h5 /fields/0/phi)
# The bulk of a deposited bed (rows 3-6 of 1-d_p cells, away from the side walls): 0.5 < phi < 0.7.
if [[ $rc == 0 && $rc2 == 0 && $(lines_of "$TMP/out") == 13 ]] &&
  awk -F, 'NR >= 4 && NR <= 7 { for (j = 3; j <= NF - 2; ++j) if (!($j > 0.5 && $j < 0.7)) bad = 1 } END { exit bad }' "$TMP/out"; then
  ok "fields: /fields/0/phi is 12 x 12 cells, the bulk between 0.5 and 0.7"
else
  bad "fields: /fields/0/phi is 12 x 12 cells, the bulk between 0.5 and 0.7" "rc=$rc rc2=$rc2 $(head -n 8 "$TMP/out" | cut -c1-80) $(stderr_text)"
fi
rc=$(rc_of snapshot snap/run.h5 --time 0.01 --out snap/view.svg)
if [[ $rc == 0 ]] && grep -q "t = 0.01 s" "$TMP/err" &&
  python3 -c 'import sys, xml.dom.minidom as m; sys.exit(len(m.parse(sys.argv[1]).getElementsByTagName("circle")) < 100)' snap/view.svg; then
  ok "snapshot draws the stored snapshot nearest to --time as a well-formed SVG"
else
  bad "snapshot draws the stored snapshot nearest to --time as a well-formed SVG" "rc=$rc $(stderr_text)"
fi
rc=$(rc_of snapshot cell/run.h5 --out cell/view.svg)
if [[ $rc == 2 && ! -e cell/view.svg ]] && grep -q "no snapshots" "$TMP/err"; then
  ok "snapshot of a run without snapshots: exit 2, nothing written"
else
  bad "snapshot of a run without snapshots: exit 2, nothing written" "rc=$rc $(stderr_text)"
fi
rc=$(rc_of run "$ci" --out stat --set simulation.duration=0.5 \
  --set 'simulation.stop_when_stationary={window = 0.2, tolerance = 0.05}')
rc2=$(rc_of export stat/run.h5 /stationarity/band_phi)
if [[ $rc == 0 && $rc2 == 0 ]] && [[ $(lines_of "$TMP/out") -ge 5 ]]; then
  ok "stop_when_stationary stops a cell run early and stores the band's phi it watched"
else
  bad "stop_when_stationary stops a cell run early and stores the band's phi it watched" "rc=$rc rc2=$rc2 $(cat "$TMP/out")"
fi
rc=$(rc_of run "$example" --out nostat --set 'simulation.stop_when_stationary={window = 1.0}')
if [[ $rc == 2 && ! -e nostat ]] && grep -q "stop_when_stationary" "$TMP/err"; then
  ok "stop_when_stationary without a cell and series is refused"
else
  bad "stop_when_stationary without a cell and series is refused" "rc=$rc $(stderr_text)"
fi
rc=$(rc_of run "$ci" --out snap2 --set simulation.duration=0.01 --set 'output.snapshots.times=[0.5]')
if [[ $rc == 2 && ! -e snap2 ]] && grep -q "output.snapshots.times\[0\]" "$TMP/err"; then
  ok "a snapshot after the end of the run is refused"
else
  bad "a snapshot after the end of the run is refused" "rc=$rc $(stderr_text)"
fi
rc=$(rc_of run "$ci" --out cell2 --set simulation.duration=0.01 --set cell.deposition.dt=1e-3)
if [[ $rc == 2 && ! -e cell2 && $(lines_of "$TMP/err") == 1 ]] && grep -q "cell.deposition.dt" "$TMP/err" &&
  grep -q "time-step limit" "$TMP/err"; then
  ok "a deposition step above its limit is refused, naming the limit"
else
  bad "a deposition step above its limit is refused, naming the limit" "rc=$rc $(stderr_text)"
fi
rc=$(rc_of bench "$ci" --steps 200 --warmup 0 --cache "$TMP/cache")
rc2=$(rc_of bench "$ci" --steps 200 --warmup 0 --cache "$TMP/cache")
if [[ $rc == 0 && $rc2 == 0 ]] && tail -n 1 "$TMP/out" | grep -Eq '^particle_steps_per_second=[0-9.e+]+$' &&
  grep -q "bed loaded from" "$TMP/err" && ls "$TMP/cache"/bed-*.h5 >/dev/null 2>&1; then
  ok "bench ends with particle_steps_per_second=..., and reuses the cached bed"
else
  bad "bench ends with particle_steps_per_second=..., and reuses the cached bed" "rc=$rc rc2=$rc2 $(cat "$TMP/out") $(stderr_text)"
fi

echo "$pass passed, $fail failed"
[[ $fail == 0 ]]
