#!/usr/bin/env bash
# Bad input end to end: every class of bad scene, study and command line is answered with exit
# code 2 and exactly the expected message ("file:line:column: key: what was expected", or the
# message and the subcommand's usage line for command-line misuse), and nothing is written: no run
# or study directory is made, an existing study directory is left byte for byte as it was.
# Usage: bash test_bad_input.sh PATH_TO_WETDEM SOURCE_DIR
set -euo pipefail

if [[ $# -ne 2 ]]; then
  echo "usage: bash $0 PATH_TO_WETDEM SOURCE_DIR" >&2
  exit 2
fi
WETDEM=$(realpath "$1")
T=$(mktemp -d "${TMPDIR:-/tmp}/wetdem_bad_input.XXXXXX")
trap 'rm -rf "$T"' EXIT
cd "$T"

pass=0
fail=0
ok() { pass=$((pass + 1)); echo "ok   $1"; }
bad() {
  fail=$((fail + 1))
  echo "FAIL $1"
  printf '%s\n' "$2" | sed 's/^/       /'
}

# Runs wetdem; passes when it exits 2, its stderr is exactly $want (or matches the glob $want
# when the name starts with "~"), its stdout is empty and nothing appeared in the working
# directory (a run's --out, a study's --dir) nor changed in the study directory "sd".
state() { find . -path ./err -prune -o -path ./out -prune -o -type f -print | sort | xargs -r sha256sum; find . -type d | sort; }
expect() {
  local name=$1 want=$2
  shift 2
  local before rc=0
  before=$(state)
  "$WETDEM" "$@" >out 2>err || rc=$?
  local got
  got=$(cat err)
  local matched=0
  if [[ $name == "~"* ]]; then
    # shellcheck disable=SC2053
    [[ $got == $want ]] && matched=1
  else
    [[ $got == "$want" ]] && matched=1
  fi
  if [[ $rc != 2 ]]; then
    bad "$name" "exit code $rc, not 2: $got"
  elif ((!matched)); then
    bad "$name" "$(printf 'expected: %s\ngot:      %s' "$want" "$got")"
  elif [[ -s out ]]; then
    bad "$name" "stdout not empty: $(head -c 300 out)"
  elif [[ $(state) != "$before" ]]; then
    bad "$name" "files changed: $(diff <(echo "$before") <(state) | head -5)"
  else
    ok "$name"
  fi
}

# The file $2 made from $1 with the one occurrence of $3 replaced by $4.
vary() {
  local text
  text=$(cat "$1")
  if [[ -z $3 ]]; then
    printf '%s\n' "$text" >"$2"
    return
  fi
  if [[ $text != *"$3"* || ${text#*"$3"} == *"$3"* ]]; then
    bad "vary $1" "'$3' is not in $1 exactly once"
  fi
  printf '%s\n' "${text/"$3"/"$4"}" >"$2"
}

# ---- the inputs (line numbers are part of the expected messages) ---------------------------
cat >drop.toml <<'EOF'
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
contact_angle_deg = 20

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
EOF
cat >cell.toml <<'EOF'
[simulation]
duration = 0.001

[[material]]
name = "beads"
density = 2000
effective_modulus = 5e6
poisson_ratio = 0.3
damping_an = 5e-6
bridge_volume = 1e-10
[cell]
size_dp = [10, 12, 12]
fill_height_dp = 8
packing_efficiency = 0.64
diameter_min = 0.83e-3
diameter_max = 1.24e-3
v_shear = 0.016
material = "beads"
[cell.deposition]
max_duration = 0.001
EOF
# The same cell recording nothing: a study on it is refused at plan time, and the cases that add
# output tables of their own start from it.
cp cell.toml bare.toml
cat >>cell.toml <<'EOF'
[output.series]
every = 0.0005
[output.fields]
every = 0.0005
window = [0.0005, 0.001]
EOF
cat >study.toml <<'EOF'
[study]
name = "bad"
base = "cell.toml"
[sweep]
gamma = [0, 0.02]
rho_p = [2000]
EOF
sed 's/base = "cell.toml"/base = "bare.toml"/' study.toml >bare_study.toml
mkdir inputs
mv drop.toml cell.toml bare.toml study.toml bare_study.toml inputs/
cd inputs
# The study directory of the valid study, registered without running anything.
"$WETDEM" study submit study.toml --backend slurm --dir sd --dry-run >/dev/null 2>&1 ||
  bad "setup: study submit --dry-run" "failed"
run_id=$(ls sd/runs | head -n 1)
mkdir empty
touch afile

# ---- scenes: `wetdem run FILE --out run` -------------------------------------------------
scene() { # NAME SRC FROM TO EXPECTED [ARGS...]
  local name=$1 src=$2 from=$3 to=$4 want=$5
  shift 5
  vary "$src" v.toml "$from" "$to"
  expect "$name" "$want" run v.toml --out run "$@"
  rm -f v.toml
}
scene "scene: unknown key, near miss" drop.toml "density = 2000" "densty = 2000" \
  "wetdem: v.toml:8:1: material: unknown key 'densty' (did you mean 'density'?)"
scene "scene: unknown key" drop.toml "dt = 1e-6" "dt = 1e-6
colour = 3" "wetdem: v.toml:3:1: simulation: unknown key 'colour'"
scene "scene: unknown table, near miss" drop.toml "[simulation]" "[simulaton]" \
  "wetdem: v.toml:1:2: top level: unknown key 'simulaton' (did you mean 'simulation'?)"
scene "scene: unknown key in [cell]" cell.toml "v_shear = 0.016" "vshear = 0.016" \
  "wetdem: v.toml:17:1: cell: unknown key 'vshear' (did you mean 'v_shear'?)"
scene "scene: wrong type (string for a number)" drop.toml "density = 2000" 'density = "2000"' \
  "wetdem: v.toml:8:11: material.density: expected a number > 0, got a string"
scene "scene: wrong type (array element)" drop.toml "gravity = [0, 0, -9.81]" 'gravity = [0, "y", -9.81]' \
  "wetdem: v.toml:4:15: simulation.gravity[1]: expected a number, got a string"
scene "scene: wrong type (table for a value)" cell.toml "material = \"beads\"" "material = { name = 1 }" \
  "wetdem: v.toml:18:12: cell.material: expected a material name, got a table"
scene "scene: wrong length" drop.toml "normal = [0, 0, 1]" "normal = [0, 1]" \
  "wetdem: v.toml:29:10: wall.normal: expected an array of 3 numbers, got 2 elements"
scene "scene: missing required value" drop.toml "duration = 0.001" "" \
  "wetdem: v.toml:1:1: [simulation]: missing required key 'duration'"
scene "scene: missing required table" drop.toml "[simulation]
dt = 1e-6
duration = 0.001
gravity = [0, 0, -9.81]" "" "wetdem: v.toml:1:1: simulation: missing required table [simulation]"
scene "scene: zero density" drop.toml "density = 2000" "density = 0" \
  "wetdem: v.toml:8:11: material.density: expected a number > 0, got 0"
scene "scene: negative density" cell.toml "density = 2000" "density = -2000" \
  "wetdem: v.toml:6:11: material.density: expected a number > 0, got -2000"
scene "scene: zero modulus" drop.toml "effective_modulus = 5e6" "effective_modulus = 0" \
  "wetdem: v.toml:9:21: material.effective_modulus: expected a number > 0, got 0"
scene "scene: negative Young's modulus" drop.toml "effective_modulus = 5e6" "youngs_modulus = -1e7" \
  "wetdem: v.toml:9:18: material.youngs_modulus: expected a number > 0, got -10000000"
scene "scene: zero radius" drop.toml "radius = 0.5e-3
position = [0, 0, 0.5e-3]" "radius = 0
position = [0, 0, 0.5e-3]" "wetdem: v.toml:17:10: particle.radius: expected a number > 0, got 0"
scene "scene: zero diameter" cell.toml "diameter_min = 0.83e-3" "diameter_min = 0" \
  "wetdem: v.toml:15:16: cell.diameter_min: expected a number in [1e-100, 1e+100], got 0"
scene "scene: zero cell size" cell.toml "size_dp = [10, 12, 12]" "size_dp = [10, 0, 12]" \
  "wetdem: v.toml:12:16: cell.size_dp[1]: expected a number > 0, got 0"
scene "scene: Poisson ratio 0.5" drop.toml "poisson_ratio = 0.3" "poisson_ratio = 0.5" \
  "wetdem: v.toml:10:17: material.poisson_ratio: expected a number in (-1, 0.5), got 0.5"
scene "scene: Poisson ratio -1" drop.toml "poisson_ratio = 0.3" "poisson_ratio = -1" \
  "wetdem: v.toml:10:17: material.poisson_ratio: expected a number in (-1, 0.5), got -1"
scene "scene: contact angle 90" drop.toml "contact_angle_deg = 20" "contact_angle_deg = 90" \
  "wetdem: v.toml:12:21: material.contact_angle_deg: expected a number in [0, 90), got 90"
scene "scene: contact angle -1" drop.toml "contact_angle_deg = 20" "contact_angle_deg = -1" \
  "wetdem: v.toml:12:21: material.contact_angle_deg: expected a number in [0, 90), got -1"
scene "scene: packing efficiency 0" cell.toml "packing_efficiency = 0.64" "packing_efficiency = 0" \
  "wetdem: v.toml:14:22: cell.packing_efficiency: expected a number in (0, 0.74], got 0"
scene "scene: packing efficiency 0.75" cell.toml "packing_efficiency = 0.64" "packing_efficiency = 0.75" \
  "wetdem: v.toml:14:22: cell.packing_efficiency: expected a number in (0, 0.74], got 0.75"
scene "scene: fill height above the box" cell.toml "fill_height_dp = 8" "fill_height_dp = 13" \
  "wetdem: v.toml:13:18: cell.fill_height_dp: expected a fill height <= the box height size_dp[2] = 12, got 13"
scene "scene: a cell too narrow for its walls" cell.toml "size_dp = [10, 12, 12]" "size_dp = [10, 3, 12]" \
  "wetdem: v.toml:12:16: cell.size_dp[1]: expected a width of at least 4.79 d_p (room for a grain of diameter_max between the glued wall layers), got 3"
scene "scene: a cell too large to build" cell.toml "size_dp = [10, 12, 12]" "size_dp = [1e6, 1e6, 1e6]" \
  "wetdem: v.toml:12:11: cell.size_dp: expected a cell of at most 1e+08 particles, got about 1.15e+13 (2.09e+12 glued, 9.41e+12 in the bed)"
scene "scene: a cell without a bed" cell.toml "fill_height_dp = 8" "fill_height_dp = 1e-9" \
  "wetdem: v.toml:13:18: cell.fill_height_dp: expected a bed of at least one particle, got none at fill_height_dp = 1e-09 and packing_efficiency = 0.64"
scene "~scene: a cell shorter than its periodic images allow" cell.toml "size_dp = [10, 12, 12]" "size_dp = [0.5, 12, 12]" \
  "wetdem: v.toml:12:12: cell.size_dp\[0\]: expected a periodic length along x of more than twice the interaction range, 2 (2 R_max + s_c + skin) = 0.00[0-9]* m, got 0.0005175 m"
scene "scene: a periodic domain shorter than the interaction range" drop.toml "[[material]]" "[domain]
min = [0, -1, -1]
max = [1e-3, 1, 1]

[[material]]" "wetdem: v.toml:8:7: domain.max: expected a periodic length along x of more than twice the interaction range, 2 (2 R_max + s_c + skin) = 0.0022 m, got 0.001 m" \
  --set "simulation.periodic=[true, false, false]"
scene "~scene: dt above the time-step limit" drop.toml "dt = 1e-6" "dt = 1e-3" \
  "wetdem: v.toml:2:6: simulation.dt: 0.001 s is above the time-step limit [0-9.]*e-0[56] s (t_c,min/10 at 0.2 m/s; the default is t_c,min/50 = [0-9.]*e-06 s); use dt <= [0-9.]*e-0[56]"
scene "~scene: deposition dt above its limit" cell.toml "max_duration = 0.001" "max_duration = 0.001
dt = 1e-4" "wetdem: v.toml:21:6: cell.deposition.dt: 0.0001 s is above the time-step limit [0-9.]*e-06 s (t_c,min/10 at 0.[0-9]* m/s; the default is t_c,min/50 = 1.[0-9]*e-06 s); use dt <= [0-9.]*e-06"
removed="removed: a threshold in joules depends on the material; use cell.deposition.until_rms_speed (in sqrt(g d_p)) and cell.deposition.until_height_drift (in d_p/s)"
scene "scene: the removed kinetic-energy criterion" cell.toml "max_duration = 0.001" "max_duration = 0.001
until_kinetic_energy = 1e-9" "wetdem: v.toml:21:24: cell.deposition.until_kinetic_energy: $removed"
scene "scene: --set of the removed kinetic-energy criterion" cell.toml "" "" \
  "wetdem: --set cell.deposition.until_kinetic_energy=1e-9: cell.deposition.until_kinetic_energy: $removed" \
  --set cell.deposition.until_kinetic_energy=1e-9
scene "scene: deposition dry not a boolean" cell.toml "max_duration = 0.001" "max_duration = 0.001
dry = 1" "wetdem: v.toml:21:7: cell.deposition.dry: expected true or false, got an integer"
scene "scene: no stable time step" cell.toml "v_shear = 0.016" "v_shear = 1e300" \
  "wetdem: v.toml:1:1: simulation.dt: no stable time step: the time-step limit is 0 s (t_c,min/10 at 1e+300 m/s); a size, density, modulus or speed is out of range"
scene "scene: too many steps" drop.toml "duration = 0.001" "duration = 1e300" \
  "wetdem: v.toml:2:6: simulation.dt: expected at most 9e+15 steps, got 1e+300 s / 1e-06 s = 1e+306 steps"
scene "scene: unknown material" drop.toml 'material = "glass"
radius = 0.5e-3
position = [0, 0, 0.5e-3]' 'material = "steel"
radius = 0.5e-3
position = [0, 0, 0.5e-3]' "wetdem: v.toml:16:12: particle.material: unknown material 'steel' (known: glass)"
scene "scene: duplicate particle id" drop.toml "id = 1" "id = 0" \
  "wetdem: v.toml:21:6: particle.id: duplicate id 0 (first at line 15)"
scene "scene: particle ids too sparse" drop.toml "id = 1" "id = 100000" \
  "wetdem: v.toml:21:6: particle.id: expected ids spread over at most 4 N + 1024 = 1032 values for N = 2 particles, got ids from 0 to 100000"
scene "scene: TOML syntax error" drop.toml "density = 2000" "density = = 2000" \
  "wetdem: v.toml:8:11: TOML syntax error: Error while parsing value: could not determine value type"
# A shear time as the walls' relative displacement: one form of it, and only in a cell.
scene "scene: a duration and a shear displacement" cell.toml "[simulation]
duration = 0.001" "[simulation]
duration = 0.001
shear_displacement_dp = 1" \
  "wetdem: v.toml:3:25: simulation.shear_displacement_dp: give either duration or shear_displacement_dp, not both"
scene "scene: a shear displacement without a cell" drop.toml "duration = 0.001" "shear_displacement = 0.001" \
  "wetdem: v.toml:3:22: simulation.shear_displacement: needs a [cell]: a shear time given as a displacement is the time the cell's walls (at -V/2 and +V/2) take to move that far against each other"
scene "scene: --set of the field windows in d_p without a cell" drop.toml "" "" \
  "wetdem: --set output.snapshots.times_dp=[1]: output.snapshots.times_dp: needs a [cell]: a shear time given as a displacement is the time the cell's walls (at -V/2 and +V/2) take to move that far against each other" \
  --set "output.snapshots.times_dp=[1]"
scene "scene: --set of an unknown key" drop.toml "" "" \
  "wetdem: --set material.glass.densty=1: unknown key 'densty' in [[material]] (did you mean 'density'?)" \
  --set material.glass.densty=1
scene "scene: --set of a non-physical value" drop.toml "" "" \
  "wetdem: --set material.glass.poisson_ratio=0.6: material.poisson_ratio: expected a number in (-1, 0.5), got 0.6" \
  --set material.glass.poisson_ratio=0.6
# Scenes that `run` and `bench` accepted and then died on with SIGSEGV, or failed on after the
# reader (found by tests/fuzz/fuzz_run.cpp; kept as seeds in tests/fuzz/seeds/run/).
particles='[[particle]]
id = 0
material = "glass"
radius = 0.5e-3
position = [0, 0, 0.5e-3]

[[particle]]
id = 1
material = "glass"
radius = 0.5e-3
position = [1.05e-3, 0, 0.5e-3]
velocity = [-0.1, 0, 0]'
no_particles="wetdem: v.toml:1:1: particle: expected at least one [[particle]] (or a [cell], which generates them), got none"
scene "scene: no particles" drop.toml "$particles" "" "$no_particles"
scene "scene: no particles (sorted)" drop.toml "$particles" "" "$no_particles" --set simulation.sort=true
vary drop.toml v.toml "$particles" ""
expect "scene: no particles (bench)" "$no_particles" bench v.toml --steps 10
rm -f v.toml
scene "scene: fields on a domain without extent in y" drop.toml "[[material]]" "[domain]
min = [0, 0, 0]
max = [0.01, 0, 0.01]

[output.fields]
every = 1e-4
window = [0, 0.001]

[[material]]" "wetdem: v.toml:8:7: domain.max: expected max > min, a finite extent, along y for [output.fields] (its grid spans the domain in y and z), got max = 0, min = 0" \
  --set "simulation.periodic=[true, false, false]"
scene "scene: a periodic length that is not finite" drop.toml "[[material]]" "[domain]
min = [-1e308, 0, 0]
max = [1e308, 0.01, 0.01]

[[material]]" "wetdem: v.toml:8:7: domain.max: expected a finite periodic length max - min along x, got 1e+308 - (-1e+308)" \
  --set "simulation.periodic=[true, false, false]"
scene "scene: a fields grid too large" bare.toml "[cell.deposition]" "[output.fields]
cell_dp = 0.01
every = 1e-4
window = [0, 0.001]
[cell.deposition]" "wetdem: v.toml:20:11: output.fields.cell_dp: expected at most 1e+06 grid cells over all windows, got 1 window of 1.44e+06 cells (of side cell_dp x d_p = 1.03e-05 m); use a larger cell_dp or fewer windows"
scene "scene: a surface profile too large" bare.toml "[cell.deposition]" "[output.series]
every = 1e-4
bin_width_dp = 1e-6
[cell.deposition]" "wetdem: v.toml:21:16: output.series.bin_width_dp: expected a surface profile of at most 1e+06 bins (strips x bins along x), got 50 x 1e+07 = 5e+08; use a larger bin_width_dp or fewer strips"
vary bare.toml c.toml "[cell.deposition]" 'walls = "flat"
[output.series]
every = 1e-4
[cell.deposition]'
scene "scene: a stationarity grid too large" c.toml "size_dp = [10, 12, 12]" "size_dp = [10, 12, 1e6]" \
  "wetdem: --set simulation.stop_when_stationary={window=0.5}: simulation.stop_when_stationary: watches a (y, z) grid of one mean diameter: expected at most 1e+06 cells, got 1.2e+07 (cell.size_dp[1] x size_dp[2])" \
  --set "simulation.stop_when_stationary={window=0.5}"
rm -f c.toml
# More threads than particles: each thread's domain without particles segfaulted. Now they run.
for cmd in "run drop.toml --out threads --quiet" "bench drop.toml --steps 10 --warmup 0"; do
  rc=0
  # shellcheck disable=SC2086
  "$WETDEM" $cmd --threads 3 >out 2>err || rc=$?
  if [[ $rc == 0 ]]; then ok "scene: more threads than particles (${cmd%% *})"
  else bad "scene: more threads than particles (${cmd%% *})" "exit code $rc: $(cat err)"; fi
done
rm -rf threads
expect "scene: a file that does not exist" "wetdem: nothing.toml: no such file" run nothing.toml --out run
expect "scene: a directory" "wetdem: empty: is a directory, not a scene file" run empty --out run

# ---- studies: `wetdem study run FILE --dir study` ---------------------------------------------
study() { # NAME FROM TO EXPECTED [ARGS...]
  local name=$1 from=$2 to=$3 want=$4
  shift 4
  vary study.toml s.toml "$from" "$to"
  expect "$name" "$want" study run s.toml --dir study --quiet "$@"
  rm -f s.toml
}
study "study: unknown key, near miss" "rho_p = [2000]" "rho = [2000]" \
  "wetdem: s.toml:6:1: sweep: unknown key 'rho' (did you mean 'rho_p'?)"
study "study: unknown table" "[sweep]" "[sweeps]" \
  "wetdem: s.toml:4:2: top level: unknown key 'sweeps' (did you mean 'sweep'?)"
study "study: wrong type" "rho_p = [2000]" 'replicas = "two"' \
  "wetdem: s.toml:6:12: sweep.replicas: expected an integer in [1, 10000], got a string"
study "study: missing name" 'name = "bad"' "" "wetdem: s.toml:1:1: [study]: missing required key 'name'"
study "study: missing base" 'base = "cell.toml"' "" \
  "wetdem: s.toml:1:1: [study]: missing required key 'base' (the scene file every run starts from)"
study "study: missing sweep" "[sweep]
gamma = [0, 0.02]
rho_p = [2000]" "" "wetdem: s.toml:1:1: sweep: missing required table [sweep]"
study "study: empty sweep table" "gamma = [0, 0.02]
rho_p = [2000]" "" "wetdem: s.toml:4:1: [sweep]: missing required key 'bond' (or 'gamma', or [[sweep.point]] tables)"
study "study: empty sweep array" "gamma = [0, 0.02]" "gamma = []" \
  "wetdem: s.toml:5:9: sweep.gamma: expected a non-empty array of numbers >= 0"
study "study: zero density" "rho_p = [2000]" "rho_p = [0]" \
  "wetdem: s.toml:6:10: sweep.rho_p[0]: expected a number > 0, got 0"
study "study: negative Bond number" "gamma = [0, 0.02]" "bond = [-1]" \
  "wetdem: s.toml:5:9: sweep.bond[0]: expected a number >= 0, got -1"
study "study: a value given twice" "gamma = [0, 0.02]" "gamma = [0.02, 0, 0.02]" \
  "wetdem: s.toml:5:19: sweep.gamma[2]: expected distinct values, got 0.02 again (first as gamma[0]): the sweep would make the same runs twice"
study "~study: a point that collides with the product" "rho_p = [2000]" "rho_p = [2000]
[[sweep.point]]
bond = 0" "wetdem: s.toml:7:1: sweep.point\[0\]: the run (Bo = 0, gamma = 0 N/m, rho_p = 2000 kg/m^3, v_shear = 0.016 m/s, replica 0) is the same run [0-9a-f]* as sweep (Bo = 0, gamma = 0 N/m, rho_p = 2000 kg/m^3, v_shear = 0.016 m/s, replica 0) at s.toml:4:1: remove one of them"
study "study: too many replicas" "rho_p = [2000]" "replicas = 100000" \
  "wetdem: s.toml:6:12: sweep.replicas: expected an integer in [1, 10000], got 100000"
study "study: too many runs" "rho_p = [2000]" "rho_p = [1000, 2000, 3000, 4000, 5000, 6000]
replicas = 10000" "wetdem: s.toml:4:1: sweep: expected at most 100000 runs, got 120000"
study "study: a base scene that does not exist" 'base = "cell.toml"' 'base = "nothing.toml"' \
  "wetdem: s.toml:3:8: study.base: expected an existing scene file, got \"nothing.toml\" (nothing.toml does not exist)"
study "study: a base that is a directory" 'base = "cell.toml"' 'base = "empty"' \
  "wetdem: s.toml:3:8: study.base: expected an existing scene file, got \"empty\" (empty is a directory)"
study "study: a bad scene override" 'base = "cell.toml"' 'base = "cell.toml"
set = ["simulation.durtion=2"]' \
  "wetdem: s.toml:4:8: study.set[0]: --set simulation.durtion=2: unknown key 'durtion' in [simulation] (did you mean 'duration'?)"
study "study: a run that does not resolve" "rho_p = [2000]" "rho_p = [2000]
v_shear = [1e300]" \
  "wetdem: s.toml:4:1: sweep: the run (Bo = 0, gamma = 0 N/m, rho_p = 2000 kg/m^3, v_shear = 1e+300 m/s, replica 0) does not resolve: cell.toml:1:1: simulation.dt: no stable time step: the time-step limit is 0 s (t_c,min/10 at 1e+300 m/s); a size, density, modulus or speed is out of range"
# Scene axes: the value's line and column, the study key, then the scene reader's message.
study "study: a scene axis over an unknown key" "rho_p = [2000]" "rho_p = [2000]
[sweep.scene]
\"cell.size_db\" = [[10, 12, 12]]" \
  "wetdem: s.toml:8:19: sweep.scene.cell.size_db[0]: --set cell.size_db=[10, 12, 12]: unknown key 'size_db' in [cell] (did you mean 'size_dp'?)"
study "study: a bad value of a scene axis" "rho_p = [2000]" "rho_p = [2000]
[sweep.scene]
\"cell.size_dp\" = [[10, 12, 12], [10, 0, 12]]" \
  "wetdem: s.toml:8:33: sweep.scene.cell.size_dp[1]: --set cell.size_dp=[10, 0, 12]: cell.size_dp[1]: expected a number > 0, got 0"
study "study: linked keys of different lengths" "rho_p = [2000]" "rho_p = [2000]
[[sweep.linked]]
\"cell.size_dp\" = [[10, 12, 12], [10, 16, 12]]
\"cell.fill_height_dp\" = [8]" \
  "wetdem: s.toml:9:25: sweep.linked[0].cell.fill_height_dp: expected 2 values, as many as cell.size_dp has (the keys of a [[sweep.linked]] table vary together), got 1"
study "study: a key the sweep derives" "rho_p = [2000]" "rho_p = [2000]
[sweep.scene]
\"cell.seed\" = [1, 2]" \
  "wetdem: s.toml:8:1: sweep.scene.cell.seed: cell.seed cannot be swept here: the seeds are the base seed + the replica: give replicas"
study "~study: a duplicated point with scene settings" "rho_p = [2000]" "rho_p = [2000]
[[sweep.point]]
gamma = 0.02
set = [\"cell.walls=flat\"]
[[sweep.point]]
gamma = 0.02
set = [\"cell.walls = flat\"]" \
  "wetdem: s.toml:10:1: sweep.point\[1\]: the run (Bo = *, gamma = 0.02 N/m, rho_p = 2000 kg/m^3, v_shear = 0.016 m/s, replica 0, cell.walls = \"flat\") is the same run [0-9a-f]* as sweep.point\[0\] (*) at s.toml:7:1: remove one of them"
# Replicas of some points: each rule's values and the rule as a whole match a point, a count of at
# least 1, only the sweep's axes.
study "study: replicas of a point the sweep does not have" 'base = "cell.toml"' 'base = "cell.toml"
[[study.replicas]]
gamma = [0.02, 0.03]
count = 2' \
  "wetdem: s.toml:5:16: study.replicas[0].gamma[1]: 0.03 matches no point of the sweep (its gamma: 0, 0.02)"
study "study: replicas at a density the sweep does not have" 'base = "cell.toml"' 'base = "cell.toml"
[[study.replicas]]
gamma = 0.02
rho_p = 850
count = 2' "wetdem: s.toml:6:9: study.replicas[0].rho_p: 850 matches no point of the sweep (its rho_p: 2000)"
study "study: a replica count of 0" 'base = "cell.toml"' 'base = "cell.toml"
[[study.replicas]]
gamma = 0.02
count = 0' \
  "wetdem: s.toml:6:9: study.replicas[0].count: expected an integer in [1, 10000] (the replicas of the points it matches), got 0"
study "study: replicas matched by a key that is not swept" 'base = "cell.toml"' 'base = "cell.toml"
[[study.replicas]]
"cell.walls" = "flat"
count = 2' \
  "wetdem: s.toml:5:1: study.replicas[0].cell.walls: 'cell.walls' is not a sweep axis: expected count and any of bond, gamma, rho_p, v_shear"
study "study: runs that record nothing the analysis uses" 'base = "cell.toml"' 'base = "bare.toml"' \
  "wetdem: s.toml:1:1: study: the runs record nothing the analysis uses: no [output.series] (A/A0, the surface) and no [output.fields] (band phi, Bo_loc, the Bo_c fit); add them to the base scene bare.toml or to study.set (configs/README.md)"
expect "study: plan of runs that record nothing" \
  "wetdem: bare_study.toml:1:1: study: the runs record nothing the analysis uses: no [output.series] (A/A0, the surface) and no [output.fields] (band phi, Bo_loc, the Bo_c fit); add them to the base scene bare.toml or to study.set (configs/README.md)" \
  study plan bare_study.toml --dir study
study "study: TOML syntax error" "[sweep]" "[sweep" \
  "wetdem: s.toml:4:7: TOML syntax error: Error while parsing table header: expected ']', saw '\\n'"
expect "study: plan of a file that does not exist" "wetdem: nothing.toml: cannot read study file" \
  study plan nothing.toml --dir study
expect "study: run of a file that does not exist" "wetdem: nothing.toml: cannot read study file" \
  study run nothing.toml --dir study

# ---- the command line ------------------------------------------------------------------------
usage() { printf 'Usage: wetdem %s\nRun '"'"'wetdem %s --help'"'"' for more information.' "$1" "$2"; }
expect "~cli: unknown subcommand" "wetdem: unknown subcommand 'frobnicate' (the subcommands are run, study, export, bench and snapshot)
*Usage: wetdem *" frobnicate
expect "cli: unknown study subcommand" "wetdem: unknown subcommand 'study frobnicate' (the study subcommands are plan, run, status, results, report, check, submit, worker, collect)
$(usage "study [OPTIONS] SUBCOMMAND" study)" study frobnicate sd
expect "cli: status of a directory that does not exist" "wetdem: nothing: no such study directory
$(usage "study status [OPTIONS] dir" "study status")" study status nothing
expect "cli: status of a directory that is not a study" "wetdem: empty: not a study directory (no catalogue.sqlite in it)
$(usage "study status [OPTIONS] dir" "study status")" study status empty
expect "cli: status of a file" "wetdem: afile: not a directory
$(usage "study status [OPTIONS] dir" "study status")" study status afile
expect "cli: results of a directory that is not a study" "wetdem: empty: not a study directory (no catalogue.sqlite in it)
$(usage "study results [OPTIONS] dir" "study results")" study results empty
expect "cli: report of a directory that is not a study" "wetdem: empty: not a study directory (no catalogue.sqlite in it)
$(usage "study report [OPTIONS] dir" "study report")" study report empty
expect "cli: collect of a directory that is not a study" "wetdem: empty: not a study directory (no catalogue.sqlite in it)
$(usage "study collect [OPTIONS] dir" "study collect")" study collect empty
expect "cli: a run id that does not exist" "wetdem: sd: no run 'XYZ' (\`wetdem study status sd\` lists the ids)
$(usage "study status [OPTIONS] dir" "study status")" study status sd --run XYZ
expect "cli: a run id of another study" "wetdem: sd: no study 'other' (the directory holds bad)
$(usage "study status [OPTIONS] dir" "study status")" study status sd --study other --run "$run_id"
expect "cli: results of a study that does not exist" "wetdem: sd: no study 'other' (the directory holds bad)
$(usage "study results [OPTIONS] dir" "study results")" study results sd --study other
expect "cli: report of a study that does not exist" "wetdem: sd: no study 'other' (the directory holds bad)
$(usage "study report [OPTIONS] dir" "study report")" study report sd --study other
expect "cli: study run into a file" "wetdem: afile: not a directory
$(usage "study run [OPTIONS] file" "study run")" study run study.toml --dir afile --quiet

# The run id that exists is accepted (and the status of the valid study directory shows it).
rc=0
"$WETDEM" study status sd --run "$run_id" >out 2>err || rc=$?
if [[ $rc == 0 && $(grep -c "^$run_id " out) == 1 && $(grep -c pending out) == 2 ]]; then
  ok "cli: status --run of an existing run shows that run alone"
else
  bad "cli: status --run of an existing run shows that run alone" "rc=$rc $(cat out err)"
fi

echo "$pass passed, $fail failed"
((fail == 0))
