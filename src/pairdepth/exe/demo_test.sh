#!/usr/bin/env bash
# End-to-end test of `pairdepth demo --preset tiny` (what CI runs of the demo): the whole
# pipeline on three simulated 4 s takes; the report exists and the UNet beats raw LQ depth;
# a rerun resumes (finds every stage done); other settings in the same folder are refused;
# the report, opened in headless Chromium at 1280x800, fits the window, shows the verdict
# and the chart in the first screen and decodes every image (the screenshot is kept in
# ARTIFACT_DIR); `--temporal` (with few steps) trains the stack and scores U → L beside
# the UNet, and its simulation, alignments and dataset, made again in another folder,
# have the first run's digests (reproducible).
# Usage: demo_test.sh PAIRDEPTH_BINARY SOURCE_DIR ARTIFACT_DIR
set -uo pipefail
BIN="$1"
SOURCE="$2"
ARTIFACTS="$3"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
fail=0
check() {
  local name="$1"
  shift
  if "$@"; then echo "ok   $name"; else echo "FAIL $name"; fail=1; fi
}

start=$(date +%s)
check "demo --preset tiny" bash -c "'$BIN' demo --preset tiny --out '$TMP/demo' > '$TMP/demo.txt' 2> '$TMP/demo.err'"
echo "   (took $(( $(date +%s) - start )) s)"
check "demo prints the table" grep -q "^| unet | [0-9.]* | 0\.[0-9]* |" "$TMP/demo.txt"
check "demo prints the report path" grep -q "^wrote $TMP/demo/report/report.html" "$TMP/demo.txt"
check "demo shows its stages" bash -c "grep -q '^== \[1/7\] simulate' '$TMP/demo.txt' && grep -q '^== \[6/7\] evaluate' '$TMP/demo.txt' && grep -q '^== \[7/7\] reconstruct' '$TMP/demo.txt'"
check "demo progress carries the stage" grep -q "\[4/7 train\] train" "$TMP/demo.err"
check "demo prints the reconstruction" grep -Eq "^chair-turn reconstruction, true poses, mean distance to the true surface: raw [0-9.]+ mm, rgf [0-9.]+ mm, unet [0-9.]+ mm, hq [0-9.]+ mm$" "$TMP/demo.txt"
check "demo: the fused meshes are near the truth, in the report" python3 -c "
import json
d = json.load(open('$TMP/demo/demo.json'))
rows = {(r['method'], r['poses']): r for r in d['reconstruction']}
assert set(rows) == {(m, p) for m in ('raw', 'rgf', 'unet') for p in ('true', 'tracked')} | {('hq', 'true')}, sorted(rows)
for r in rows.values():
    assert 0 < r['mean_to_truth_mm'] < 25, r
assert rows[('hq', 'true')]['mean_to_truth_mm'] < rows[('raw', 'true')]['mean_to_truth_mm'], rows
html = open('$TMP/demo/report/report.html').read()
assert 'id=\"reconstruction\"' in html
assert html.index('id=\"reconstruction\"') < html.index('<details><summary>Run settings')
"
check "demo reconstruction outputs" test -s "$TMP/demo/recon/recon.json" -a -s "$TMP/demo/recon/unet_true.ply" \
  -a -s "$TMP/demo/recon/distance_to_truth.png" -a -s "$TMP/demo/recon-sim/seq000/truth/surface.ply"
check "demo outputs" test -s "$TMP/demo/report/report.html" -a -s "$TMP/demo/report/report.json" \
  -a -s "$TMP/demo/model/model.json" -a -s "$TMP/demo/dataset/manifest.json" \
  -a -s "$TMP/demo/dataset-check.png" -a -s "$TMP/demo/sim/seq000/alignment-check.png" \
  -a -s "$TMP/demo/demo.json"
check "demo denoised a test take" bash -c "ls '$TMP'/demo/denoised/*/frames.csv >/dev/null"
check "demo: UNet beats raw, alignment found" python3 -c "
import json
d = json.load(open('$TMP/demo/demo.json'))
r = json.load(open('$TMP/demo/report/report.json'))
names = [m['name'] for m in r['methods']]
assert names == ['raw', 'bf', 'jbf', 'rgf', 'unet'], names
assert r['split'] == 'Ptest', r['split']
raw = r['methods'][0]['metrics']['rmse_mm']; unet = r['methods'][4]['metrics']['rmse_mm']
assert unet < 0.9 * raw, (unet, raw)
assert abs(d['unet_to_raw'] - unet / raw) < 1e-9
assert len(d['alignments']) == 3
# The tiny demo's 4 s takes give 5-25 matches a frame: the aligner reports a translation
# sigma of 1-4.5 mm there, and the error (2-10.5 mm) moves by millimetres between CPUs
# (SIFT's SIMD paths differ). 20 mm and 0.5 deg still catch a failed alignment (~10 cm).
for a in d['alignments']:
    assert a['time_offset_error_ms'] < 3.0, a
    assert a['translation_error_mm'] < 20.0 and a['rotation_error_deg'] < 0.5, a
"
mkdir -p "$ARTIFACTS"
check "report in a real browser" "$SOURCE/scripts/check_report_in_browser" \
  "$TMP/demo/report/report.html" "$ARTIFACTS/report_first_screen.png" --width 1280 --height 800 \
  --section reconstruction "$ARTIFACTS/report_reconstruction.png"
check "demo rerun resumes" bash -c "'$BIN' demo --preset tiny --out '$TMP/demo' > '$TMP/demo2.txt' 2>&1 && grep -q '^resuming the demo' '$TMP/demo2.txt' && grep -q '(aligned before)' '$TMP/demo2.txt' && grep -q '^| unet |' '$TMP/demo2.txt'"
check "demo refuses other settings" bash -c "! '$BIN' demo --preset tiny --seed 2 --out '$TMP/demo' > '$TMP/demo3.txt' 2>&1 && grep -q 'holds a demo run with other settings' '$TMP/demo3.txt'"
mkdir -p "$TMP/mine" && echo precious > "$TMP/mine/notes.txt"
check "demo never empties a user folder" bash -c "! '$BIN' demo --preset tiny --force --out '$TMP/mine' > '$TMP/demo4.txt' 2>&1 && grep -q 'is not a demo folder' '$TMP/demo4.txt' && test -s '$TMP/mine/notes.txt'"
start=$(date +%s)
check "demo --preset tiny --temporal" bash -c "'$BIN' demo --preset tiny --temporal --train-steps 20 --eval-frames 6 --out '$TMP/temporal' > '$TMP/temporal.txt' 2> '$TMP/temporal.err'"
echo "   (took $(( $(date +%s) - start )) s)"
check "temporal demo prints the stack's verdict" grep -q "^stack U → L vs the UNet: [0-9.]* × its RMSE" "$TMP/temporal.txt"
check "temporal demo: the stack, scored beside the UNet; the same first stages as the first run" python3 -c "
import json, re
d = json.load(open('$TMP/temporal/demo.json'))
r = json.load(open('$TMP/temporal/report/report.json'))
names = [m['name'] for m in r['methods']]
assert names == ['raw', 'bf', 'jbf', 'rgf', 'unet', 'temporal'], names
t = d['temporal']
assert 0.5 < t['temporal_to_unet'] < 1.5 and t['temporal_flicker_mm'] > 0, t
for member in ['U1', 'U2', 'U', 'L']:
    open('$TMP/temporal/models/' + member + '/model.json')
first = json.load(open('$TMP/demo/demo.json'))['digests']
for stage in ['simulate', 'align', 'build-dataset']:
    assert d['digests'][stage] == first[stage], (stage, d['digests'][stage], first[stage])
assert d['digests']['train'] != first['train']  # other steps, other weights
"
exit $fail
