#!/usr/bin/env bash
# wetdem study report, end to end on configs/studies/ci.toml (four short runs of the CI cell, with
# fields and a snapshot each):
#  - the report is one HTML file with every figure inline, and each figure is also a non-empty
#    .svg (well-formed XML) and .png next to it;
#  - the page names no external resource (no http:, https:, src=, url( to a file, <link>, @import);
#  - headless Chromium renders it to a non-empty PNG with exit 0 (skipped, saying so, without
#    chromium);
#  - the content: the paper's Bo_c values next to ours, the study file's text, every run;
#  - findings.csv next to the page: every finding row, its verdict, the figures it names exist;
#    the page opens with the findings table;
#  - without rsvg-convert on PATH the report is still written and says that PNGs were skipped;
#  - a run that is not done is shown as missing, not left out;
#  - a directory without a catalogue is exit 2.
# Usage: test_report.sh WETDEM SOURCE_DIR
set -u
WETDEM=$1
SRC=$2
STUDY=$SRC/configs/studies/ci.toml
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fails=0
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }

"$WETDEM" study run "$STUDY" --dir "$T/ci" --quiet >"$T/run.log" 2>&1 || { bad "study run: $(tail -3 "$T/run.log")"; }
ids=$("$WETDEM" study status "$T/ci" | awk 'length($1) == 16 && $1 ~ /^[0-9a-f]+$/ && $6 == "done" { print $1 }')
[ "$(echo "$ids" | grep -c .)" -eq 4 ] && ok "the CI study's 4 runs are done" || bad "runs: $("$WETDEM" study status "$T/ci")"

# --- the report ------------------------------------------------------------------------------
"$WETDEM" study report "$T/ci" >"$T/rep.out" 2>"$T/rep.err"
rc=$?
R=$T/ci/report
HTML=$R/report.html
[ $rc -eq 0 ] && [ -s "$HTML" ] && ok "report written to DIR/report/report.html: $(cat "$T/rep.err" | head -1)" ||
  bad "report: rc $rc $(cat "$T/rep.err")"

# Every figure: the A/A0 plots per V, a phi map and a snapshot per run (both gammas at both V),
# the phi-Bo_loc fit plot per V, the band width W(z) and surface z_surf(y) plots per V.
expected="area_V0.016 area_V0.16 phi_bo_V0.016 phi_bo_V0.16"
expected="$expected regime_width_V0.016 regime_width_V0.16 regime_surface_V0.016 regime_surface_V0.16"
for id in $ids; do expected="$expected phi_$id snapshot_$id"; done
missing=""
for f in $expected; do
  for ext in svg png; do [ -s "$R/$f.$ext" ] || missing="$missing $f.$ext"; done
done
[ -z "$missing" ] && ok "all $(echo $expected | wc -w) figures exist as non-empty SVG and PNG" || bad "figure files missing or empty:$missing ($(ls "$R"))"
n_svg=$(ls "$R"/*.svg | wc -l)
n_fig=$(grep -o '<figure' "$HTML" | wc -l)
[ "$n_svg" -eq "$(echo $expected | wc -w)" ] && [ "$n_fig" -ge "$n_svg" ] &&
  ok "the page inlines every figure ($n_fig <figure>s, $n_svg SVG files)" || bad "$n_fig figures in the page, $n_svg SVG files"
bad_xml=""
for f in "$R"/*.svg; do
  python3 -c 'import sys, xml.dom.minidom as m; m.parse(sys.argv[1])' "$f" 2>/dev/null || bad_xml="$bad_xml $(basename "$f")"
done
[ -z "$bad_xml" ] && ok "every SVG file is well-formed XML" || bad "malformed SVG:$bad_xml"
for f in "$R"/*.png; do
  [ "$(head -c 8 "$f" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ] || { bad "$(basename "$f") is not a PNG"; break; }
done

# --- self-contained: no external resource ----------------------------------------------------
ext_refs=$(grep -oiE 'https?:[^"<> ]*|src[[:space:]]*=[^>]{0,40}|url\([^#)][^)]*\)|<link[^>]*>|@import[^;]*|<img[^>]*>|<script[^>]*src' "$HTML" | head -5)
[ -z "$ext_refs" ] && ok "the page names no external resource (no http:, https:, src=, url( to a file, <link>, @import)" ||
  bad "external references in the page: $ext_refs"
grep -q '<svg ' "$HTML" && ! grep -q '<?xml' "$HTML" && ok "figures are inline <svg> elements" || bad "no inline SVG"

# --- content -----------------------------------------------------------------------------------
grep -q '80.58' "$HTML" && grep -q '159.11' "$HTML" && ok "the paper's Bo_c (80.58 slow, 159.11 fast) are in the report" || bad "paper's Bo_c missing"
rows=$(grep -cE '<tr><td>0\.(016|16)</td><td>φ0' "$HTML")
[ "$rows" -eq 4 ] && ok "Bo_c table: free and fixed-phi0 fits at both V" || bad "Bo_c table has $rows rows"
# A fit row has a number or says why there is none; never NaN.
grep -qi '>nan<\|nan \[' "$HTML" && bad "a NaN in the report" || ok "no NaN printed"
grep -q 'name = &quot;ci&quot;' "$HTML" && ok "the study file's text is in the provenance" || bad "study text missing"
grep -q 'viridis' "$HTML" && ok "the phi colour scale is stated" || bad "colour scale not stated"
n_ids=0
for id in $ids; do grep -q "<code>$id</code>" "$HTML" && n_ids=$((n_ids + 1)); done
[ $n_ids -eq 4 ] && ok "every run is in the run table" || bad "$n_ids of 4 runs in the report"
# The regime section: a verdict (band, blocks or undetermined) and its reason for every run.
n_verdicts=$(grep -cE '<td class="(pass|fail|missing)">(band|blocks|undetermined)</td>' "$HTML")
[ "$n_verdicts" -eq 4 ] && ok "the regime table has a verdict for each of the 4 runs" || bad "regime verdicts: $n_verdicts of 4"
"$WETDEM" study results "$T/ci" >"$T/results.csv"
col=$(head -1 "$T/results.csv" | tr ',' '\n' | grep -nx regime | cut -d: -f1)
if [ -n "$col" ]; then
  names=$(tail -n +2 "$T/results.csv" | cut -d, -f"$col" | sort -u | tr '\n' ' ')
  tail -n +2 "$T/results.csv" | cut -d, -f"$col" | grep -qvxE 'band|blocks|undetermined' &&
    bad "study results: a regime that is not band, blocks or undetermined: $names" ||
    ok "study results has a regime column, by name ($names)"
else
  bad "study results has no regime column"
fi
grep -q 'no two runs of this study' "$HTML" && grep -q 'No verdict' "$HTML" &&
  ok "equal-Bo comparison and collapse check say why they are empty (no equal-Bo pair in the CI study)" ||
  bad "equal-Bo / collapse sections"

# --- the findings table (study/findings.hpp): findings.csv next to the page, every row ----------
# The CI study has one dry and one cohesive run at each speed, so the rows' verdicts follow from
# its shape: one run per side has no interval (inconclusive), two γ are no slope (not measured),
# no equal-Bo pair (not measured), two runs per speed are fewer than a bootstrap needs.
if python3 - "$R" <<'PY'
import csv, os, sys
r = sys.argv[1]
rows = list(csv.DictReader(open(os.path.join(r, "findings.csv"), encoding="utf-8")))
head = "id,finding,paper,quantity,wetdem,value,lo,hi,n,verdict,reason,figure".split(",")
fails = []
if list(rows[0].keys()) != head: fails.append("header %s" % list(rows[0].keys()))
ids = [x["id"] for x in rows]
want = ["dry_flat_V0.016", "dry_flat_V0.16", "cohesive_band_V0.016", "cohesive_band_V0.16",
        "area_gamma_V0.016", "area_gamma_V0.16", "collapse", "fast_dilation", "fast_heave",
        "phi_bo_V0.016", "phi_bo_V0.16", "bo_c_V0.016", "bo_c_V0.16", "bo_c_order"]
if ids != want: fails.append("ids %s" % ids)
for x in rows:
    if x["verdict"] not in ("reproduced", "not reproduced", "inconclusive", "not measured"):
        fails.append("%s: verdict %r" % (x["id"], x["verdict"]))
    if not x["reason"]: fails.append("%s: no reason" % x["id"])
    f = x["figure"]
    if f.endswith(".svg") and not os.path.getsize(os.path.join(r, f)): fails.append("%s: %s" % (x["id"], f))
    if f.startswith("report.html#"):
        if ('id="%s"' % f.split("#")[1]) not in open(os.path.join(r, "report.html"), encoding="utf-8").read():
            fails.append("%s: no anchor %s" % (x["id"], f))
v = {x["id"]: x["verdict"] for x in rows}
expect = {"dry_flat_V0.016": "inconclusive", "dry_flat_V0.16": "inconclusive",
          "area_gamma_V0.016": "not measured", "collapse": "not measured",
          "fast_dilation": "inconclusive", "bo_c_V0.016": "inconclusive", "bo_c_order": "inconclusive"}
for k, e in expect.items():
    if v.get(k) != e: fails.append("%s: %s, expected %s" % (k, v.get(k), e))
if float(rows[0]["value"]) <= 0 or rows[0]["n"] != "1": fails.append("dry_flat_V0.016: value %s n %s" % (rows[0]["value"], rows[0]["n"]))
print("; ".join(fails))
sys.exit(1 if fails else 0)
PY
then ok "findings.csv: all 14 rows, verdicts as the CI study's shape implies, every figure named is there"
else bad "findings.csv (above)"; fi
n_rows=$(grep -c '<tr id="finding-' "$HTML")
[ "$n_rows" -eq 14 ] && [ "$(grep -n '<h2 id="findings">' "$HTML" | cut -d: -f1)" -lt "$(grep -n '<h2 id="area">' "$HTML" | cut -d: -f1)" ] &&
  ok "the report opens with the findings table (14 rows)" || bad "findings table: $n_rows rows"

# --- headless Chromium renders the page ----------------------------------------------------------
if command -v chromium >/dev/null 2>&1; then
  timeout 120 chromium --headless --no-sandbox --disable-gpu --user-data-dir="$T/chromium" \
    --screenshot="$T/shot.png" --window-size=1200,3000 "file://$HTML" >"$T/chromium.log" 2>&1
  rc=$?
  [ $rc -eq 0 ] && [ -s "$T/shot.png" ] && ok "headless Chromium renders the report ($(stat -c %s "$T/shot.png") bytes of PNG)" ||
    bad "chromium: rc $rc $(tail -3 "$T/chromium.log")"
else
  echo "skip: chromium is not installed (Debian package chromium): the page was not rendered"
fi

# --- --out, and no PNG converter ---------------------------------------------------------------
"$WETDEM" study report "$T/ci" --out "$T/elsewhere/r.html" 2>"$T/rep2.err"
[ $? -eq 0 ] && [ -s "$T/elsewhere/r.html" ] && [ -s "$T/elsewhere/area_V0.016.svg" ] &&
  ok "--out writes the page and its figures there" || bad "--out: $(cat "$T/rep2.err")"
PATH=/nonexistent "$WETDEM" study report "$T/ci" --out "$T/nopng/r.html" 2>"$T/rep3.err"
[ $? -eq 0 ] && [ -s "$T/nopng/r.html" ] && [ -s "$T/nopng/area_V0.016.svg" ] && ! ls "$T"/nopng/*.png >/dev/null 2>&1 &&
  grep -q 'PNGs skipped: rsvg-convert not found' "$T/nopng/r.html" &&
  ok "without rsvg-convert: SVGs and the page, and the page says PNGs were skipped" || bad "no converter: $(cat "$T/rep3.err")"

# --- missing data: a run not done is shown as such --------------------------------------------
cp -r "$T/ci" "$T/partial"
rm -rf "$T/partial/report"
victim=$(echo "$ids" | tail -1)
rm -f "$T/partial/runs/$victim/run.h5"
sqlite3 "$T/partial/catalogue.sqlite" "UPDATE runs SET status = 'pending' WHERE id = '$victim'"
"$WETDEM" study report "$T/partial" 2>"$T/rep4.err"
rc=$?
P=$T/partial/report/report.html
[ $rc -eq 0 ] && grep -q "run $victim is pending" "$P" && grep -q 'class="placeholder"' "$P" &&
  grep -q "<code>$victim</code>" "$P" && [ ! -e "$T/partial/report/phi_$victim.svg" ] &&
  ok "a pending run is listed as missing, with placeholders for its figures" || bad "missing data: $(cat "$T/rep4.err")"

# --- bad input ----------------------------------------------------------------------------------
"$WETDEM" study report "$T/none" 2>"$T/rep5.err"
rc=$?
[ $rc -eq 2 ] && grep -q "no such study directory" "$T/rep5.err" && ok "no catalogue: exit 2" || bad "no catalogue: rc $rc $(cat "$T/rep5.err")"

echo "report tests: $fails failed"
[ $fails -eq 0 ]
