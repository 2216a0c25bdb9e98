#!/usr/bin/env bash
# End-to-end tests of the pairdepth command line: what a user types and sees.
# Usage: cli_test.sh PAIRDEPTH_BINARY SOURCE_DIR
set -uo pipefail
BIN="$1"
SRC="$2"
SAMPLE="$SRC/data/samples/open3d_rgbd"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
passed=0
failed=0

check() {  # check NAME COMMAND...: the command must succeed
  local name="$1"; shift
  if "$@"; then passed=$((passed + 1)); else failed=$((failed + 1)); echo "FAIL: $name"; fi
}

# expect_error NAME PATTERN ARGS...: pairdepth ARGS must exit non-zero, print exactly one
# line on stderr matching PATTERN, and nothing on stdout.
expect_error() {
  local name="$1" pattern="$2"; shift 2
  "$BIN" --quiet "$@" >"$TMP/out" 2>"$TMP/err"
  local rc=$?
  local lines
  lines=$(wc -l <"$TMP/err")
  if [ $rc -ne 0 ] && [ "$lines" -eq 1 ] && grep -Eq -- "$pattern" "$TMP/err" && [ ! -s "$TMP/out" ]; then
    passed=$((passed + 1))
  else
    failed=$((failed + 1))
    echo "FAIL: $name (rc=$rc, $lines stderr lines, want /$pattern/):"; cat "$TMP/err"
  fi
}

json_value() {  # json_value FILE KEY -> the number/string after "KEY":
  python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])' "$1" "$2"
}

# --help on the tool and on every command.
check "help" "$BIN" --help >/dev/null
for cmd in info convert simulate align build-dataset filter train denoise eval demo fuse export dataset; do
  check "$cmd --help" bash -c "'$BIN' $cmd --help | grep -q Usage"
done
check "version" bash -c "'$BIN' --version | grep -Eq '^[0-9]+\.[0-9]+'"

# info on the shipped Open3D sample: known figures.
check "info text" bash -c "'$BIN' --quiet info '$SAMPLE' > '$TMP/info.txt'"
check "info text has frame count" grep -q "frames        5 over 0.133 s" "$TMP/info.txt"
check "info json" bash -c "'$BIN' --quiet info --json '$SAMPLE' > '$TMP/info.json'"
check "frame_count" test "$(json_value "$TMP/info.json" frame_count)" = 5
check "fps_mean" python3 -c "import json; d=json.load(open('$TMP/info.json')); assert abs(d['fps_mean']-30)<1e-6"
check "valid share" python3 -c "import json; d=json.load(open('$TMP/info.json')); assert 0.8<d['valid_depth_share']<0.95, d['valid_depth_share']"
check "intrinsics" python3 -c "import json; d=json.load(open('$TMP/info.json')); assert d['depth_camera']['fx']==525 and d['depth_camera']['cx']==319.5"

# convert, then the native copy has the same figures.
check "convert" "$BIN" --quiet convert "$SAMPLE" "$TMP/native" >/dev/null
check "native files" test -f "$TMP/native/recording.json" -a -f "$TMP/native/frames.csv"
check "info native" bash -c "'$BIN' --quiet info --json '$TMP/native' > '$TMP/native.json'"
check "same figures" python3 -c "
import json
a=json.load(open('$TMP/info.json')); b=json.load(open('$TMP/native.json'))
for k in ['frame_count','duration_s','valid_depth_share','depth_median_m','depth_camera']:
    assert a[k]==b[k], (k, a[k], b[k])
assert b['format']=='native'"
check "depth bytes kept" cmp "$SAMPLE/depth/00003.png" "$TMP/native/depth/000003.png"

# Nothing is overwritten without --force, and a refused run leaves the folder as it was.
echo keep >"$TMP/native/user-file"
expect_error "no overwrite" "already exists; pass --force" convert "$SAMPLE" "$TMP/native"
check "user file kept" test -f "$TMP/native/user-file"
check "force" "$BIN" --quiet convert --force "$SAMPLE" "$TMP/native" >/dev/null
check "forced output replaced" test ! -e "$TMP/native/user-file"
check "no partial folders" bash -c "! ls -a '$TMP' | grep -q partial"

# Bad input: one clear line naming the file, non-zero exit, no output left behind.
expect_error "missing folder" "no such file or folder" info "$TMP/nope"
mkdir -p "$TMP/empty"
expect_error "not a recording" "not a recording" info "$TMP/empty"
# Container files (device recordings) are told by their first bytes; a broken one is one line.
printf '\x1a\x45\xdf\xa3garbage' >"$TMP/broken.mkv"
expect_error "corrupt mkv" "broken.mkv: not a Matroska file" info "$TMP/broken.mkv"
expect_error "corrupt mkv convert" "broken.mkv: not a Matroska file" convert "$TMP/broken.mkv" "$TMP/mkv-out"
check "no output after a corrupt mkv" test ! -e "$TMP/mkv-out"
printf '#ROSBAG V2.0\ngarbage' >"$TMP/broken.bag"
expect_error "corrupt bag" "broken.bag: not a readable ROS bag" align --lq "$TMP/broken.bag" --hq "$SAMPLE" --out "$TMP/a.json"
check "no alignment after a corrupt bag" test ! -e "$TMP/a.json"
echo x >"$TMP/notes.txt"
expect_error "not a recording file" "notes.txt: not a recording file" info "$TMP/notes.txt"
cp -r "$TMP/native" "$TMP/bad"
head -c 3000 "$SAMPLE/depth/00002.png" >"$TMP/bad/depth/000002.png"
expect_error "truncated depth" "000002.png: truncated PNG" info --sample-frames 0 "$TMP/bad"
expect_error "truncated depth convert" "000002.png: truncated PNG" convert "$TMP/bad" "$TMP/bad-out"
check "no output after failure" test ! -e "$TMP/bad-out"
check "no partial after failure" bash -c "! ls -a '$TMP' | grep -q partial"
cp -r "$TMP/native" "$TMP/nonmono"
printf 'index,timestamp_s,color,depth\n0,0.5,color/000000.jpg,depth/000000.png\n1,0.2,color/000001.jpg,depth/000001.png\n' >"$TMP/nonmono/frames.csv"
expect_error "non-monotonic" "frames.csv line 3: timestamp 0.2 is not after 0.5 on line 2" info "$TMP/nonmono"
printf '' >"$TMP/nonmono/frames.csv"
expect_error "empty frames.csv" "frames.csv: file is empty" info "$TMP/nonmono"
cp -r "$TMP/native" "$TMP/nan"
sed -i 's/"fx": 525.0/"fx": NaN/' "$TMP/nan/recording.json"
expect_error "NaN in recording.json" "recording.json line [0-9]+ column [0-9]+: invalid JSON" info "$TMP/nan"
sed -i 's/"fx": NaN/"fx": -525.0/' "$TMP/nan/recording.json"
expect_error "negative fx" "recording.json: depth_camera.fx: must be a positive number" info "$TMP/nan"
expect_error "bad format flag" "--from: unknown format 'kinect'" info --from kinect "$SAMPLE"
expect_error "tum on open3d" "rgb.txt: file does not exist" info --from tum "$SAMPLE"
expect_error "bad log level" "unknown level 'loud'" --log-level loud info "$SAMPLE"

# --config: fills options the command line did not set; the command line wins.
printf '{"info": {"sample-frames": 2, "fps": 15}}' >"$TMP/config.json"
check "config applies" bash -c "'$BIN' --quiet --config '$TMP/config.json' info --json '$SAMPLE' > '$TMP/c.json'"
check "config fps" python3 -c "import json; d=json.load(open('$TMP/c.json')); assert abs(d['fps_mean']-15)<1e-6 and d['depth_frames_sampled']==2, d"
check "flag beats config" bash -c "'$BIN' --quiet --config '$TMP/config.json' info --json --fps 10 '$SAMPLE' > '$TMP/c2.json'"
check "flag fps" python3 -c "import json; d=json.load(open('$TMP/c2.json')); assert abs(d['fps_mean']-10)<1e-6"
printf '{"info": {"sample-framez": 2}}' >"$TMP/typo.json"
expect_error "config typo" "unknown option \"sample-framez\"" --config "$TMP/typo.json" info "$SAMPLE"
check "print-config" bash -c "'$BIN' --print-config info --fps 12 '$SAMPLE' | python3 -c 'import json,sys; d=json.load(sys.stdin); assert d[\"info\"][\"fps\"]==12'"

# simulate: a tiny pair that info reads as ordinary recordings; the same seed twice gives
# identical files; bad flags are refused before anything is written.
check "simulate" "$BIN" --quiet simulate --preset tiny --seconds 1 --seed 4 --preview --out "$TMP/sim" >/dev/null
check "simulate again" "$BIN" --quiet simulate --preset tiny --seconds 1 --seed 4 --out "$TMP/sim2" >/dev/null
check "simulate layout" test -f "$TMP/sim/simulation.json" -a -f "$TMP/sim/seq000/truth.json" -a -f "$TMP/sim/seq000/preview.png"
check "simulate deterministic" cmp "$TMP/sim/seq000/lq/depth/000005.png" "$TMP/sim2/seq000/lq/depth/000005.png"
check "info on simulated LQ" bash -c "'$BIN' --quiet info --json '$TMP/sim/seq000/lq' > '$TMP/lq.json'"
check "simulated LQ is 80x60 at ~30 fps" python3 -c "import json; d=json.load(open('$TMP/lq.json')); assert d['depth_camera']['width']==80 and abs(d['fps_nominal']-30)<1, d"
# The simulated sensor captures on a frame grid and stamps with noise: info says so, with
# the truth's period; the 5-frame sample is too short to tell.
check "simulated LQ clock regular" python3 -c "import json; d=json.load(open('$TMP/lq.json'))['capture_clock']; t=json.load(open('$TMP/sim/seq000/truth.json')); assert d['regular'] and abs(1/d['period_s']-t['lq']['fps'])<0.3 and d['noise_s']<0.004, (d, t['lq'])"
check "short sample clock not judged" python3 -c "import json; d=json.load(open('$TMP/info.json'))['capture_clock']; assert not d['regular'] and 'at least 8' in d['reason'], d"
expect_error "simulate no overwrite" "already exists; pass --force" simulate --preset tiny --out "$TMP/sim"
expect_error "simulate bad preset" "--preset: unknown preset 'huge'" simulate --preset huge --out "$TMP/sim3"
expect_error "simulate bad lq-noise key" '--lq-noise: unknown LQ noise parameter "white"' simulate --preset tiny --lq-noise '{"white": 1}' --out "$TMP/sim3"
expect_error "simulate lq-noise out of range" 'lowfreq_temporal_share: must be in \[0, 1\], got 1.5' simulate --preset tiny --lq-noise '{"lowfreq_temporal_share": 1.5}' --out "$TMP/sim3"
check "simulate bad lq-noise leaves no folder" test ! -e "$TMP/sim3"
check "simulate --lq-noise from a truth.json" "$BIN" --quiet simulate --preset tiny --seconds 0.3 --seed 4 --lq-noise "$TMP/sim/seq000/truth.json" --out "$TMP/sim4" >/dev/null
check "simulate --lq-noise recorded" python3 -c "import json; a=json.load(open('$TMP/sim/seq000/truth.json'))['lq']['noise']; b=json.load(open('$TMP/sim4/seq000/truth.json'))['lq']['noise']; assert a==b, (a,b)"
# simulate --scene chair-turn: the true surface (binary PLY) and one subject pose per LQ
# frame, the first the identity, the arc in truth.json.
check "simulate chair-turn" "$BIN" --quiet simulate --preset tiny --scene chair-turn --turn-arc-deg 60 --seed 2 --out "$TMP/chair" >/dev/null
check "chair-turn truth" python3 -c "
import json
t = json.load(open('$TMP/chair/seq000/truth.json'))
assert t['scene'] == 'chair-turn' and t['chair_turn']['arc_deg'] == 60, t.get('chair_turn')
assert open('$TMP/chair/seq000/truth/surface.ply', 'rb').read(40).startswith(b'ply\nformat binary_little_endian 1.0\n')
poses = [l.split() for l in open('$TMP/chair/seq000/truth/subject_poses.txt') if not l.startswith('#')]
assert len(poses) == len(t['lq']['frames']) and all(len(p) == 8 for p in poses), len(poses)
assert [float(x) for x in poses[0][1:]] == [0, 0, 0, 0, 0, 0, 1], poses[0]
"
expect_error "simulate bad turn arc" "--turn-arc-deg: must be in \[10, 360\] degrees, got 5" simulate --preset tiny --scene chair-turn --turn-arc-deg 5 --out "$TMP/sim3"
check "no output after refusal" test ! -e "$TMP/sim3"

# align: a short default-preset pair (the tiny one has too few keypoints), then its outputs.
check "simulate short default pair" "$BIN" --quiet simulate --seconds 2 --seed 5 --out "$TMP/pair" >/dev/null
check "align" bash -c "'$BIN' --quiet align --lq '$TMP/pair/seq000/lq' --hq '$TMP/pair/seq000/hq' --frames 24 --rematch-iterations 1 --out '$TMP/alignment.json' --plot '$TMP/loss.png' --check '$TMP/check.png' > '$TMP/align.txt'"
check "align prints the offset" grep -q "^Δ = " "$TMP/align.txt"
check "align pictures" test -s "$TMP/loss.png" -a -s "$TMP/check.png"
check "align recovers Δ and the rig" python3 -c "
import json, math
a = json.load(open('$TMP/alignment.json')); t = json.load(open('$TMP/pair/seq000/truth.json'))
assert a['format'] == 'pairdepth-alignment', a['format']
assert abs(a['time_offset_s'] - t['time_offset_s']) < 0.003, (a['time_offset_s'], t['time_offset_s'])
ta, tt = a['lq_from_hq']['translation_m'], t['lq_from_hq']['translation_m']
assert math.dist(ta, tt) < 0.005, (ta, tt)
assert len(a['loss_curve']) > 100 and a['residuals']['inliers'] > 100
assert a['options']['feature_width_used'] == 640, a['options']  # 60 frames fill --frames 24
"
expect_error "align no overwrite" "alignment.json.*already exists; pass --force" align --lq "$TMP/pair/seq000/lq" --hq "$TMP/pair/seq000/hq" --out "$TMP/alignment.json"
expect_error "align missing LQ" "nothing-here" align --lq "$TMP/nothing-here" --hq "$TMP/pair/seq000/hq" --out "$TMP/a2.json"
expect_error "align refuses a pair without keypoints" "cannot fix the extrinsic" align --lq "$TMP/sim/seq000/lq" --hq "$TMP/sim/seq000/hq" --out "$TMP/a3.json" --plot "$TMP/a3.png"
check "no output after a refusal" test ! -e "$TMP/a3.json" -a ! -e "$TMP/a3.png"
expect_error "align bad option" "--features: unknown feature type 'surf'" align --lq "$TMP/pair/seq000/lq" --hq "$TMP/pair/seq000/hq" --out "$TMP/a4.json" --features surf
# At the default log level stderr holds the project's own lines only (no glog/Ceres lines).
check "align stderr: the project's lines only" bash -c "'$BIN' align --lq '$TMP/pair/seq000/lq' --hq '$TMP/pair/seq000/hq' --frames 24 --rematch-iterations 1 --out '$TMP/a5.json' 2>'$TMP/align.err' >/dev/null && test -s '$TMP/align.err' && ! grep -Ev '^\[[0-9]{2}:[0-9]{2}:[0-9]{2} [A-Z]\] ' '$TMP/align.err'"
# Reader options reach align.
expect_error "align reader options" "lq/rgb.txt: file does not exist" align --from tum --lq "$TMP/pair/seq000/lq" --hq "$TMP/pair/seq000/hq" --out "$TMP/a6.json"
# A known clock offset: only the extrinsic is solved, and build-dataset takes the result.
DELTA=$(json_value "$TMP/pair/seq000/truth.json" time_offset_s)
check "align --time-offset" bash -c "'$BIN' --quiet align --lq '$TMP/pair/seq000/lq' --hq '$TMP/pair/seq000/hq' --frames 24 --rematch-iterations 1 --time-offset '$DELTA' --out '$TMP/given.json' > '$TMP/given.txt'"
check "align --time-offset prints it as given" grep -q "^Δ = .* ms (given" "$TMP/given.txt"
check "align --time-offset writes the source and the rig" python3 -c "
import json, math
a = json.load(open('$TMP/given.json')); t = json.load(open('$TMP/pair/seq000/truth.json'))
assert a['time_offset_source'] == 'given' and a['time_offset_std_s'] == 0 and a['time_offset_s'] == t['time_offset_s'], a['time_offset_source']
assert a['confidence'] is None and a['loss_curve'] == [], a['confidence']
assert math.dist(a['lq_from_hq']['translation_m'], t['lq_from_hq']['translation_m']) < 0.005
assert a['extrinsic_determined'] is True and a['warnings'] == []
"
expect_error "align --time-offset outside the overlap" "--time-offset 500 s pairs no LQ frame with an HQ frame within 15 ms" align --lq "$TMP/pair/seq000/lq" --hq "$TMP/pair/seq000/hq" --time-offset 500 --out "$TMP/a7.json"
expect_error "align --time-offset has no loss curve" "--plot: there is no loss curve" align --lq "$TMP/pair/seq000/lq" --hq "$TMP/pair/seq000/hq" --time-offset 0 --plot "$TMP/a7.png" --out "$TMP/a7.json"
check "no output after the refusals" test ! -e "$TMP/a7.json" -a ! -e "$TMP/a6.json"
# A known extrinsic: only Δ is solved.
check "align --extrinsic" "$BIN" --quiet align --lq "$TMP/pair/seq000/lq" --hq "$TMP/pair/seq000/hq" --frames 24 --rematch-iterations 1 --extrinsic "$TMP/given.json" --out "$TMP/known.json"
check "align --extrinsic keeps it" python3 -c "
import json
a = json.load(open('$TMP/known.json')); g = json.load(open('$TMP/given.json')); t = json.load(open('$TMP/pair/seq000/truth.json'))
assert a['lq_from_hq'] == g['lq_from_hq'] and a['extrinsic_source'].endswith('given.json'), a['extrinsic_source']
assert a['time_offset_source'] == 'estimated' and abs(a['time_offset_s'] - t['time_offset_s']) < 0.003
"
expect_error "align --time-offset with --extrinsic" "nothing to estimate" align --lq "$TMP/pair/seq000/lq" --hq "$TMP/pair/seq000/hq" --time-offset 0 --extrinsic "$TMP/given.json" --out "$TMP/a8.json"
# A still pair (one frame each, the same instant) aligns with --time-offset 0 and builds a dataset.
check "simulate a still pair" "$BIN" --quiet simulate --seconds 10 --seed 3 --still --time-offset 0 --out "$TMP/still" >/dev/null
expect_error "align a still pair without Δ" "finding the clock offset needs at least 3 \(a still pair aligns with --time-offset 0\)" align --lq "$TMP/still/seq000/lq" --hq "$TMP/still/seq000/hq" --out "$TMP/still.json"
check "align a still pair" "$BIN" --quiet align --lq "$TMP/still/seq000/lq" --hq "$TMP/still/seq000/hq" --time-offset 0 --out "$TMP/still.json" >/dev/null
check "build-dataset from a still pair" bash -c "'$BIN' --quiet build-dataset --pair '$TMP/still/seq000/lq' '$TMP/still/seq000/hq' '$TMP/still.json' --out '$TMP/still-ds' >/dev/null && python3 -c \"import json; m=json.load(open('$TMP/still-ds/manifest.json')); assert len(m['samples']) == 1, len(m['samples'])\""
# One rig over two takes (here the same pair twice): rig.json and an alignment per take.
check "align --pair --out-dir" bash -c "'$BIN' --quiet align --pair '$TMP/pair/seq000/lq' '$TMP/pair/seq000/hq' --pair '$TMP/pair/seq000/lq' '$TMP/pair/seq000/hq' --frames 24 --rematch-iterations 1 --out-dir '$TMP/rig' > '$TMP/rig.txt'"
check "align --pair writes rig.json and the takes" python3 -c "
import json
r = json.load(open('$TMP/rig/rig.json'))
assert r['format'] == 'pairdepth-rig' and r['joint_takes'] == 2, r['joint_takes']
assert [t['alignment'] for t in r['takes']] == ['take00/alignment.json', 'take01/alignment.json'], r['takes']
a = json.load(open('$TMP/rig/take00/alignment.json'))
assert a['lq_from_hq'] == r['lq_from_hq'] and 'joint over 2 takes' in a['extrinsic_source']
"
check "align --pair prints the joint rig" grep -q "^joint lq_from_hq over 2 takes" "$TMP/rig.txt"
expect_error "align --pair without --out-dir" "--pair: give --out-dir" align --pair "$TMP/pair/seq000/lq" "$TMP/pair/seq000/hq"
expect_error "align --pair no overwrite" "rig.*already exists; pass --force" align --pair "$TMP/pair/seq000/lq" "$TMP/pair/seq000/hq" --out-dir "$TMP/rig"
# A list of takes split over two shards (a job array), each take aligned on its own into
# one folder: take00 is the single-take alignment (but for its timings); take02 (no keypoints) is
# refused by name with a non-zero exit while its shard's other take is written.
EACH=(--pair "$TMP/pair/seq000/lq" "$TMP/pair/seq000/hq" --pair "$TMP/pair/seq000/lq" "$TMP/pair/seq000/hq" --pair "$TMP/sim/seq000/lq" "$TMP/sim/seq000/hq" --frames 24 --rematch-iterations 1 --out-dir "$TMP/each")
"$BIN" --quiet align "${EACH[@]}" --shard 0/2 >"$TMP/each0.txt" 2>"$TMP/each0.err"
check "align --shard 0/2 fails on its refused take" test $? -ne 0
check "align --shard names the refused take" grep -Eq "^error: 1 of 2 takes refused .*take02: .*cannot fix the extrinsic" "$TMP/each0.err"
check "align --shard 1/2" "$BIN" --quiet align "${EACH[@]}" --shard 1/2
check "align --shard: a take equals its single alignment" python3 -c "
import json
a = json.load(open('$TMP/each/take00/alignment.json')); b = json.load(open('$TMP/a5.json'))
for k in ('timing_s', 'cpu_timing_s'): a.pop(k); b.pop(k)
assert a == b, [k for k in a if a[k] != b.get(k)]"
check "align --shard: the shards share the folder" test -f "$TMP/each/take01/alignment.json" -a ! -e "$TMP/each/take02" -a ! -e "$TMP/each/rig.json"
expect_error "align --shard no overwrite" "take01 already exists; pass --force" align "${EACH[@]}" --shard 1/2
expect_error "align --shard bad" "--shard" align "${EACH[@]}" --shard 2/2
expect_error "align --each with a missing recording" "nothing-here.*(no such|does not exist)" align --pair "$TMP/nothing-here" "$TMP/pair/seq000/hq" --out-dir "$TMP/each-missing" --each
check "align --each with a missing recording writes nothing" test ! -e "$TMP/each-missing"
expect_error "align --each without --pair" "--each goes with --pair" align --lq "$TMP/pair/seq000/lq" --hq "$TMP/pair/seq000/hq" --out "$TMP/a7.json" --each

# build-dataset: the aligned pair with the simulator's person masks; then a build killed
# part-way and resumed must give the same bytes as one uninterrupted build.
P="$TMP/pair/seq000"
check "build-dataset" bash -c "'$BIN' --quiet build-dataset --pair '$P/lq' '$P/hq' '$TMP/alignment.json' --mask folder --mask-dir '$P/truth/mask' --warp points --out '$TMP/ds' --check '$TMP/ds.png' > '$TMP/ds.txt'"
check "build-dataset prints the table" grep -q "^seq000 " "$TMP/ds.txt"
check "build-dataset contact sheet" test -s "$TMP/ds.png"
check "build-dataset manifest" python3 -c "
import json, os
m = json.load(open('$TMP/ds/manifest.json'))
assert m['format'] == 'pairdepth-dataset' and m['max_gap_s'] == 0.015, m['format']
assert [s['name'] for s in m['sequences']] == ['seq000'] and m['sequences'][0]['fold'] == 'P1'
assert len(m['samples']) > 25, len(m['samples'])
for s in m['samples']:
    assert abs(s['dt_s']) <= 0.015
    for k in ('lq_color', 'lq_depth', 'target_depth', 'target_color', 'mask'):
        assert os.path.isfile(os.path.join('$TMP/ds', s[k])), s[k]
assert sum(s['target_valid_share'] for s in m['samples']) / len(m['samples']) > 0.2
"
expect_error "build-dataset no overwrite" "ds already exists; pass --force" build-dataset --pair "$P/lq" "$P/hq" "$TMP/alignment.json" --out "$TMP/ds"
expect_error "build-dataset alignment of another pair" "was made for another pair" build-dataset --pair "$TMP/sim/seq000/lq" "$TMP/sim/seq000/hq" "$TMP/alignment.json" --out "$TMP/ds2"
expect_error "build-dataset masks without folders" "give one --mask-dir per --pair" build-dataset --pair "$P/lq" "$P/hq" "$TMP/alignment.json" --mask folder --out "$TMP/ds2"
expect_error "build-dataset unknown warp" "--warp: unknown method 'splats' \\(points or mesh\\)" build-dataset --pair "$P/lq" "$P/hq" "$TMP/alignment.json" --warp splats --out "$TMP/ds2"
check "no dataset after refusals" test ! -e "$TMP/ds2" -a ! -e "$TMP/ds2.partial"
check "build-dataset defaults (mesh, mask range)" "$BIN" --quiet build-dataset --pair "$P/lq" "$P/hq" "$TMP/alignment.json" --out "$TMP/ds-mesh"
check "the default dataset: mesh targets over the range mask, checked against the LQ" python3 -c "
import json
m = json.load(open('$TMP/ds-mesh/manifest.json'))
assert m['options']['warp'] == 'mesh' and m['mask_source'] == 'range', m['options']
assert m['options']['hidden_tolerance'] == 0.02 and m['options']['lq_gross_bound'] == 0.3, m['options']
t = m['sequences'][0]['target_check']
assert t['lq_compared_pixels'] > 100000 and t['disagreeing_share'] < 0.002, t
assert all('lq_disagreeing_pixels' in s for s in m['samples'])
"
check "build-dataset --warp mesh" "$BIN" --quiet build-dataset --pair "$P/lq" "$P/hq" "$TMP/alignment.json" --mask folder --mask-dir "$P/truth/mask" --out "$TMP/ds-mesh-person"
check "mesh targets cover twice the figure" python3 -c "
import json
share = lambda d: (lambda m: sum(s['target_valid_share'] for s in m['samples']) / len(m['samples']))(json.load(open(d + '/manifest.json')))
assert share('$TMP/ds-mesh-person') > 2 * share('$TMP/ds'), (share('$TMP/ds-mesh-person'), share('$TMP/ds'))
"
check "build-dataset uninterrupted" "$BIN" --quiet build-dataset --threads 1 --pair "$P/lq" "$P/hq" "$TMP/alignment.json" --out "$TMP/ds-a" >/dev/null
"$BIN" --quiet build-dataset --threads 1 --pair "$P/lq" "$P/hq" "$TMP/alignment.json" --out "$TMP/ds-b" >/dev/null &
sleep 0.7; kill -9 $! 2>/dev/null; wait $! 2>/dev/null
check "build-dataset resumed" "$BIN" --quiet build-dataset --threads 1 --pair "$P/lq" "$P/hq" "$TMP/alignment.json" --out "$TMP/ds-b" >/dev/null
check "resumed build is byte-identical" diff -r "$TMP/ds-a" "$TMP/ds-b"
# Sharded: the pair list (here the same take twice, as seq000 and seq000-2) built as shards
# 0/2 and 1/2, then merged, is the single build of the list byte for byte.
TWO=(--pair "$P/lq" "$P/hq" "$TMP/alignment.json" --pair "$P/lq" "$P/hq" "$TMP/alignment.json")
check "build-dataset two pairs" "$BIN" --quiet build-dataset "${TWO[@]}" --out "$TMP/ds-two" >/dev/null
check "build-dataset --shard 0/2" bash -c "'$BIN' --quiet build-dataset ${TWO[*]@Q} --shard 0/2 --out '$TMP/ds-shard0' | grep -q '^shard 0/2 of 2 pairs'"
check "build-dataset --shard 1/2" "$BIN" --quiet build-dataset "${TWO[@]}" --shard 1/2 --out "$TMP/ds-shard1" >/dev/null
check "dataset merge" bash -c "'$BIN' --quiet dataset merge '$TMP/ds-shard1' '$TMP/ds-shard0' --out '$TMP/ds-merged' | grep -q '^merged 2 shards: 2 sequences'"
check "merged shards equal the single build" diff -r "$TMP/ds-two" "$TMP/ds-merged"
expect_error "build-dataset bad shard" "--shard '2/2': expected K/N with 0 <= K < N" build-dataset "${TWO[@]}" --shard 2/2 --out "$TMP/ds-x"
expect_error "merge a missing shard" "shard 1/2 is missing" dataset merge "$TMP/ds-shard0" --out "$TMP/ds-x"
expect_error "merge a plain dataset" "ds-two/manifest.json: not a shard" dataset merge "$TMP/ds-two" --out "$TMP/ds-x"
expect_error "merge no overwrite" "ds-merged already exists; pass --force" dataset merge "$TMP/ds-shard0" "$TMP/ds-shard1" --out "$TMP/ds-merged"
check "no dataset after merge refusals" test ! -e "$TMP/ds-x"

# train: a few steps of a small UNet on that dataset; the model folder is complete.
check "train" bash -c "'$BIN' --quiet train --dataset '$TMP/ds' --out '$TMP/model' --width 4 --levels 2 --steps 8 --steps-per-epoch 4 --crop 48 --batch 2 --val-frames 2 > '$TMP/train.txt'"
check "train prints the best epoch" grep -q "^best: epoch" "$TMP/train.txt"
check "model folder" test -s "$TMP/model/model.json" -a -s "$TMP/model/weights.pt" -a -s "$TMP/model/training_log.csv" -a -s "$TMP/model/loss.png"
check "model.json records the training" python3 -c "
import json
m = json.load(open('$TMP/model/model.json'))
assert m['architecture']['width'] == 4 and m['training']['mask']['source'] == 'folder', m['training']
assert m['metrics']['steps'] == 8 and m['metrics']['val_rmse_mm'] > 0, m['metrics']
"
expect_error "train no overwrite" "model already exists; pass --force" train --dataset "$TMP/ds" --out "$TMP/model"
expect_error "train resume without a run" "--resume: no unfinished run" train --dataset "$TMP/ds" --out "$TMP/model2" --resume
expect_error "train on the test fold" "Ptest is the test fold" train --dataset "$TMP/ds" --out "$TMP/model2" --folds Ptest
expect_error "train without a dataset" "manifest.json: not found" train --dataset "$TMP/nothing" --out "$TMP/model2"
# Data-parallel: two ranks on loopback (the torchrun variables), the global batch split
# between them; rank 0 alone reports and writes.
PORT=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
TRAIN_DDP=(train --dataset "$TMP/ds" --out "$TMP/model-ddp" --width 4 --levels 2 --steps 4 --steps-per-epoch 2 --crop 48 --batch 2 --val-frames 2 --threads 1)
WORLD_SIZE=2 RANK=1 MASTER_ADDR=127.0.0.1 MASTER_PORT=$PORT "$BIN" --quiet "${TRAIN_DDP[@]}" >"$TMP/ddp1.txt" 2>&1 &
check "train on 2 ranks" bash -c "WORLD_SIZE=2 RANK=0 MASTER_ADDR=127.0.0.1 MASTER_PORT=$PORT '$BIN' --quiet ${TRAIN_DDP[*]@Q} > '$TMP/ddp0.txt'"
wait $!
check "rank 1 succeeded silently" test ! -s "$TMP/ddp1.txt"
check "rank 0 reports the group" grep -q "^data-parallel over 2 ranks: " "$TMP/ddp0.txt"
check "2-rank model folder" python3 -c "
import json
m = json.load(open('$TMP/model-ddp/model.json'))
assert m['training']['distributed']['world_size'] == 2 and m['metrics']['steps'] == 4, m['training']"
expect_error "train rank out of range" "RANK / --rank: need 0..1 for a world of 2, got 2" train --dataset "$TMP/ds" --out "$TMP/m-x" --world-size 2 --rank 2
expect_error "train batch that does not split" "--batch 3: the global batch must split evenly over the 2 ranks" train --dataset "$TMP/ds" --out "$TMP/m-x" --world-size 2 --batch 3
expect_error "train nccl on CPU" "--dist-backend nccl: this LibTorch has no NCCL" train --dataset "$TMP/ds" --out "$TMP/m-x" --world-size 2 --dist-backend nccl --width 4 --levels 2
expect_error "train L batch that does not split" "--l-batch 3: the global batch must split evenly over the 2 ranks" train --stage all --dataset "$TMP/ds" --out "$TMP/m-x" --world-size 2 --l-batch 3
RANK=one expect_error "train bad RANK variable" "RANK='one': not an integer" train --dataset "$TMP/ds" --out "$TMP/m-x"
PORT2=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
expect_error "train rank alone times out" "joining the group at 127.0.0.1:$PORT2 failed \(.*\): not every rank joined within 2 s; start all 2 ranks" train --dataset "$TMP/ds" --out "$TMP/m-x" --world-size 2 --master-port "$PORT2" --dist-timeout-s 2
check "no model after the refusals" test ! -e "$TMP/m-x" -a ! -e "$TMP/m-x.partial"
# export: the trained model to ONNX (dynamic size), run by OpenCV DNN over the LQ take
# with the masks it was trained with and compared with LibTorch; FP16 at a fixed size is
# about half the file; every refusal is one line and leaves no file.
check "export --check" bash -c "'$BIN' --quiet export --model '$TMP/model' --out '$TMP/model.onnx' --check '$P/lq' --mask-dir '$P/truth/mask' --check-frames 3 > '$TMP/export.txt'"
check "export check within 0.1 mm" python3 -c "
import re
t = open('$TMP/export.txt').read()
d = float(re.search(r'check over 3 frames of .*: largest \|OpenCV DNN - LibTorch\| ([0-9.]+) mm', t).group(1))
assert d <= 0.1, t
assert re.search(r'^wrote .*model.onnx \([0-9.]+ MB\)$', t, re.M), t"
check "export carries its metadata" bash -c "grep -aq opencv_dnn_check '$TMP/model.onnx' && grep -aq validation_rmse_mm '$TMP/model.onnx' && grep -aq pairdepth_version '$TMP/model.onnx'"
check "export --fp16" bash -c "'$BIN' --quiet export --model '$TMP/model' --out '$TMP/model16.onnx' --fp16 --height 120 --width 160 > /dev/null"
check "fp16 is about half" python3 -c "
import os
r = os.path.getsize('$TMP/model16.onnx') / os.path.getsize('$TMP/model.onnx')
assert 0.3 < r < 0.65, r"
expect_error "export no overwrite" "model.onnx already exists; pass --force" export --model "$TMP/model" --out "$TMP/model.onnx"
expect_error "export missing model" "nothing: model folder not found" export --model "$TMP/nothing" --out "$TMP/x.onnx"
expect_error "export damaged model" "model.json" export --model "$TMP/ds" --out "$TMP/x.onnx"
expect_error "export not .onnx" "--out .*x.pt: expected a file name ending in .onnx" export --model "$TMP/model" --out "$TMP/x.pt"
expect_error "export half a size" "--height 10 --width 0: give both" export --model "$TMP/model" --height 10 --out "$TMP/x.onnx"
expect_error "export temporal single" "--temporal needs a stack folder" export --model "$TMP/model" --temporal --out "$TMP/x.onnx"
expect_error "export bad opset" "--opset 11: pairdepth exports opsets 13 to 17" export --model "$TMP/model" --opset 11 --out "$TMP/x.onnx"
expect_error "export check of another size" "its depth frames are 480x640, the export.s fixed size is 40x40" export --model "$TMP/model" --height 40 --width 40 --check "$P/lq" --mask-dir "$P/truth/mask" --out "$TMP/x.onnx"
expect_error "export check options alone" "--check-frames, --mask and --mask-dir: only used with --check REC" export --model "$TMP/model" --check-frames 2 --out "$TMP/x.onnx"
expect_error "export check missing masks" "--mask folder .*: pass --mask-dir DIR" export --model "$TMP/model" --check "$P/lq" --out "$TMP/x.onnx"
check "no export output after refusals" test ! -e "$TMP/x.onnx" -a ! -e "$TMP/x.pt"
# The two-level stack: this one-take dataset (all P1) cannot be stacked; the refusals name
# the stage, the folds and the missing pieces (train/temporal_trainer_test runs the stack).
expect_error "train bad stage" "--stage 'bogus': expected unet, unets, predict" train --stage bogus --dataset "$TMP/ds" --out "$TMP/stack"
expect_error "stack needs P1 and P2" "needs at least one sequence in each of P1 and P2" train --stage all --dataset "$TMP/ds" --out "$TMP/stack"
expect_error "temporal before predict" "no first-level predictions; run pairdepth train --stage predict" train --stage temporal --dataset "$TMP/ds" --out "$TMP/stack"
expect_error "stack into a model folder" "holds a single model" train --stage all --dataset "$TMP/ds" --out "$TMP/model"
expect_error "denoise --temporal with a single model" "L/model.json: not found; --temporal needs a stack folder" denoise --temporal --model "$TMP/model" --in "$P/lq" --out "$TMP/den-t"
expect_error "reset gap without --temporal" "--reset-gap-ms: only used with --temporal" denoise --reset-gap-ms 100 --model "$TMP/model" --in "$P/lq" --out "$TMP/den-t"
check "no temporal output after refusals" test ! -e "$TMP/den-t" -a ! -e "$TMP/stack"

# filter: each baseline over a tiny simulated pair. HQ: colour not registered to depth, so
# JBF registers the colour into the depth view; LQ: registered (and its tiny-preset depth is
# quantised into plateaus a filter leaves alone). The output keeps the frames, their
# timestamps, the colour files and every hole (the valid share over all frames is unchanged).
SIMLQ="$TMP/sim/seq000/lq"
SIMHQ="$TMP/sim/seq000/hq"
check "filter rgf" bash -c "'$BIN' --quiet filter --method rgf --in '$SIMHQ' --out '$TMP/hq-rgf' > '$TMP/filter.txt'"
check "filter prints a summary" grep -q "^filtered 29 frames with rgf" "$TMP/filter.txt"
printf '{"sigma_color_m": 0.05, "sigma_space_px": 3}' >"$TMP/bf.json"
check "filter bf from a file" bash -c "'$BIN' --quiet filter --method bf --params '$TMP/bf.json' --in '$SIMHQ' --out '$TMP/hq-bf' >/dev/null"
check "filter jbf on unregistered HQ" bash -c "'$BIN' --quiet filter --method jbf --params '{\"sigma_color\": 12}' --in '$SIMHQ' --out '$TMP/hq-jbf' >/dev/null"
check "filter jbf on registered LQ" bash -c "'$BIN' --quiet filter --method jbf --in '$SIMLQ' --out '$TMP/lq-jbf' >/dev/null"
for out in hq-rgf hq-bf hq-jbf; do
  check "$out same timestamps" cmp "$SIMHQ/frames.csv" "$TMP/$out/frames.csv"
  check "$out same colour" cmp "$SIMHQ/color/000003.jpg" "$TMP/$out/color/000003.jpg"
  check "$out depth changed" bash -c "! cmp -s '$SIMHQ/depth/000003.png' '$TMP/$out/depth/000003.png'"
done
check "filter records its parameters" python3 -c "
import json; d = json.load(open('$TMP/hq-bf/filter.json'))
assert d['params'] == {'method': 'bf', 'diameter': 0, 'sigma_color_m': 0.05, 'sigma_space_px': 3.0}, d"
for rec in "$SIMLQ" "$SIMHQ" "$TMP/hq-rgf" "$TMP/hq-bf" "$TMP/hq-jbf" "$TMP/lq-jbf"; do
  "$BIN" --quiet info --json --sample-frames 0 "$rec" >"$rec.info.json"
done
check "filter keeps holes and frames" python3 -c "
import json
pairs = [('$SIMHQ', '$TMP/hq-rgf'), ('$SIMHQ', '$TMP/hq-bf'), ('$SIMHQ', '$TMP/hq-jbf'), ('$SIMLQ', '$TMP/lq-jbf')]
for a, b in pairs:
    a, b = json.load(open(a + '.info.json')), json.load(open(b + '.info.json'))
    for k in ['frame_count', 'duration_s', 'valid_depth_share', 'depth_camera', 'color_camera', 'registered']:
        assert a[k] == b[k], (k, a[k], b[k])
    assert abs(a['depth_median_m'] - b['depth_median_m']) < 0.05, (a['depth_median_m'], b['depth_median_m'])
"
expect_error "filter no overwrite" "hq-rgf already exists; pass --force" filter --method rgf --in "$SIMHQ" --out "$TMP/hq-rgf"
check "filter force" bash -c "'$BIN' --quiet filter --force --method bf --in '$SIMHQ' --out '$TMP/hq-rgf' >/dev/null"
check "forced filter output replaced" grep -q '"bf"' "$TMP/hq-rgf/filter.json"
expect_error "filter into its input" "is the input recording" filter --force --method bf --in "$SIMLQ" --out "$SIMLQ"
expect_error "filter no method" "--method: required" filter --in "$SIMLQ" --out "$TMP/f1"
expect_error "filter bad method" "--method: unknown filter method 'median' \(expected bf, jbf or rgf\)" filter --method median --in "$SIMLQ" --out "$TMP/f1"
expect_error "filter bad value" "--params: sigma_color_m: must be a positive number" filter --method bf --params '{"sigma_color_m": -1}' --in "$SIMLQ" --out "$TMP/f1"
expect_error "filter unknown parameter" "--params: unknown parameter \"sigma\" for rgf" filter --method rgf --params '{"sigma": 1}' --in "$SIMLQ" --out "$TMP/f1"
expect_error "filter bad JSON" "--params line 1 column [0-9]+: invalid JSON" filter --method rgf --params '{"sigma_color_m": }' --in "$SIMLQ" --out "$TMP/f1"
printf '{"method": "bf"}' >"$TMP/bf2.json"
expect_error "filter method mismatch" "bf2.json: method: 'bf' does not match the requested method 'rgf'" filter --method rgf --params "$TMP/bf2.json" --in "$SIMLQ" --out "$TMP/f1"
expect_error "filter missing params file" "nope.json" filter --method rgf --params "$TMP/nope.json" --in "$SIMLQ" --out "$TMP/f1"
expect_error "filter missing input" "nothing-here" filter --method rgf --in "$TMP/nothing-here" --out "$TMP/f1"
check "no filter output after refusals" test ! -e "$TMP/f1"
check "no partial filter folders" bash -c "! ls -a '$TMP' | grep -q partial"

# denoise: without `pairdepth train` (not yet here) no model folder can be made from the
# command line, so only the refusals are checked end to end (infer/denoiser_test.cc runs
# real models through DenoiseRecording). Each is one line naming the file, with no output.
expect_error "denoise missing model" "nomodel: model folder does not exist" denoise --model "$TMP/nomodel" --in "$SIMLQ" --out "$TMP/den"
mkdir -p "$TMP/badmodel"
printf '{"format": "pairdepth-model",' >"$TMP/badmodel/model.json"
expect_error "denoise corrupt model.json" "badmodel/model.json line [0-9]+ column [0-9]+: invalid JSON" denoise --model "$TMP/badmodel" --in "$SIMLQ" --out "$TMP/den"
mkdir -p "$TMP/noweights"
cat >"$TMP/noweights/model.json" <<'JSON'
{"format": "pairdepth-model", "version": 1,
 "architecture": {"type": "unet", "input_channels": 8, "width": 2, "levels": 4, "residual": true, "batch_norm": true, "fill_holes": true},
 "normalization": {"depth_offset_m": 2.0, "depth_scale_m": 1.0, "color_mean_rgb": [0.5, 0.5, 0.5], "color_std_rgb": [0.25, 0.25, 0.25]},
 "weights": {"file": "weights.pt", "bytes": 1000, "fnv1a64": "3f0c9a1d2e4b5a67", "parameters": 100}}
JSON
expect_error "denoise model without weights" "noweights/weights.pt: file does not exist" denoise --model "$TMP/noweights" --in "$SIMLQ" --out "$TMP/den"
head -c 1000 /dev/zero >"$TMP/noweights/weights.pt"
expect_error "denoise weights of another model" "noweights/weights.pt: checksum [0-9a-f]+ differs from model.json's" denoise --model "$TMP/noweights" --in "$SIMLQ" --out "$TMP/den"
expect_error "denoise bad device" "--device 'tpu': expected cpu or cuda" denoise --device tpu --model "$TMP/noweights" --in "$SIMLQ" --out "$TMP/den"
expect_error "denoise into its input" "is the input recording" denoise --force --model "$TMP/noweights" --in "$SIMLQ" --out "$SIMLQ"
expect_error "denoise no overwrite" "hq-rgf already exists; pass --force" denoise --model "$TMP/noweights" --in "$SIMLQ" --out "$TMP/hq-rgf"
expect_error "denoise missing input" "nothing-here" denoise --model "$TMP/noweights" --in "$TMP/nothing-here" --out "$TMP/den"
check "no denoise output after refusals" test ! -e "$TMP/den"

# eval: raw and a tuned BF on the dataset built above. Its one sequence is in P1, so the
# default test split is empty and refused; --split all evaluates it (tuning then overlaps,
# which the command notes). Tuned on 2 half-size frames to stay quick.
check "eval" bash -c "'$BIN' --quiet eval --dataset '$TMP/ds' --split all --methods raw,bf --tune-frames 2 --tune-scale 0.5 --frames 8 --show-frames 2 --model '$TMP/model' --out '$TMP/report' > '$TMP/eval.txt'"
check "eval prints the table" grep -q "^| raw | [0-9.]* | 1.000 |" "$TMP/eval.txt"
check "eval prints the report path" grep -q "^wrote $TMP/report/report.html" "$TMP/eval.txt"
check "eval prints stage times" grep -q "^time: tune bf [0-9.]* s, read samples" "$TMP/eval.txt"
check "eval notes the overlap" grep -q "^note: the tuning folds P1+P2 overlap" "$TMP/eval.txt"
check "eval report files" test -s "$TMP/report/report.json" -a -s "$TMP/report/report.md" -a -s "$TMP/report/report.html" -a -s "$TMP/report/per_frame.csv"
check "eval report.json" python3 -c "
import json
r = json.load(open('$TMP/report/report.json'))
assert r['format'] == 'pairdepth-eval-report' and r['split'] == 'P1+P2+Ptest', r['split']
assert r['evaluated_samples'] == 8 and r['split_samples'] > 25, (r['evaluated_samples'], r['split_samples'])
assert [m['name'] for m in r['methods']] == ['raw', 'bf']
raw, bf = [m['metrics'] for m in r['methods']]
assert 5 < raw['rmse_mm'] < 200 and raw['mae_mm'] <= raw['rmse_mm'] and raw['frames'] == 8, raw
assert abs(sum(b['share'] for b in raw['bands']) - 1) < 1e-9 and 0.5 < raw['coverage'] <= 1
assert 1 <= raw['flicker_pairs'] == r['consecutive_pairs'] <= 7 and raw['flicker_mm'] > 0 and len(raw['distance_bins']) > 0
assert r['methods'][1]['ratio_to_raw'] < 1.0, r['methods'][1]['ratio_to_raw']
info = r['methods'][1]['info']
assert info['tuned'] and len(info['tune_samples']) == 2 and info['tune_scale'] == 0.5, info
assert 'within 30 %' in info['objective'], info['objective']
same = r['methods'][0]['same_pixels']
assert abs(same['rmse_mm'] - r['methods'][0]['common_rmse_mm']) < 1e-9 and 0 <= same['gross_share'] < 0.01, same
assert 0 <= r['reference_without_lq_share'] < 0.5 and r['warnings'] == [], r['warnings']
"
check "eval heads with the pixels the LQ measured" bash -c "grep -n 'On the pixels the LQ measured' '$TMP/eval.txt' | head -1 | grep -q '^[0-9]*:' && [ \$(grep -n 'On the pixels the LQ measured' '$TMP/eval.txt' | cut -d: -f1 | head -1) -lt \$(grep -n 'On all target pixels in the mask' '$TMP/eval.txt' | cut -d: -f1 | head -1) ]"
check "eval HTML is self-contained" bash -c "! grep -Eq 'https?:' '$TMP/report/report.html' && grep -q 'data:image/png;base64,' '$TMP/report/report.html'"
check "eval HTML has definitions and curves" bash -c "grep -q 'MSE (mm)' '$TMP/report/report.html' && grep -q 'Training curves' '$TMP/report/report.html'"
check "eval Markdown table" grep -q "^| bf | " "$TMP/report/report.md"
check "eval with given parameters" bash -c "'$BIN' --quiet eval --dataset '$TMP/ds' --split P1 --methods raw,bf --params-bf '{\"sigma_color_m\": 0.05}' --frames 3 --out '$TMP/report2' >/dev/null"
check "eval used the given parameters" python3 -c "
import json; i = json.load(open('$TMP/report2/report.json'))['methods'][1]['info']
assert not i['tuned'] and i['params']['sigma_color_m'] == 0.05, i"
expect_error "eval empty split" "--split: the dataset has no samples in Ptest; it has P1 \([0-9]+ samples\)" eval --dataset "$TMP/ds" --methods raw --out "$TMP/r3"
expect_error "eval unknown method" "--methods: unknown method 'median' \(known: raw, bf" eval --dataset "$TMP/ds" --split all --methods raw,median --out "$TMP/r3"
expect_error "eval bad split" "--split: unknown split 'train'" eval --dataset "$TMP/ds" --split train --methods raw --out "$TMP/r3"
expect_error "eval missing dataset" "nothing-here/manifest.json: not found" eval --dataset "$TMP/nothing-here" --split all --methods raw --out "$TMP/r3"
expect_error "eval no overwrite" "report already exists; pass --force" eval --dataset "$TMP/ds" --split all --methods raw --out "$TMP/report"
expect_error "eval params without the method" "--params-rgf: 'rgf' is not among --methods" eval --dataset "$TMP/ds" --split all --methods raw --params-rgf '{}' --out "$TMP/r3"
expect_error "eval missing model log" "nope/training_log.csv: file does not exist" eval --dataset "$TMP/ds" --split all --methods raw --model "$TMP/nope" --out "$TMP/r3"
check "no report after refusals" test ! -e "$TMP/r3"
check "eval force" bash -c "'$BIN' --quiet eval --force --dataset '$TMP/ds' --split all --methods raw --frames 2 --out '$TMP/report' >/dev/null"
check "forced report replaced" python3 -c "
import json; r = json.load(open('$TMP/report/report.json')); assert [m['name'] for m in r['methods']] == ['raw']"
check "no partial report folders" bash -c "! ls -a '$TMP' | grep -q 'report.*partial'"

# demo: bad options are refused, with one line, before anything is written (the run
# itself is exe/demo_test).
expect_error "demo bad preset" "--preset: unknown preset 'huge'" demo --preset huge --out "$TMP/demo"
expect_error "demo too few takes" "--sequences: need at least 3" demo --sequences 2 --out "$TMP/demo"
check "demo wrote nothing" test ! -e "$TMP/demo"

# mesh-distance: two parallel planes 5 mm apart (A as PLY, B as OBJ: any format), both ways;
# the heat-map files; refusals name the file and leave nothing behind.
check "mesh-distance --help" bash -c "'$BIN' mesh-distance --help | grep -q Usage"
python3 - "$TMP" <<'PY'
import sys
tmp = sys.argv[1]
def grid(n, z):
    v = [(-0.5 + i / n, -0.5 + j / n, z) for j in range(n + 1) for i in range(n + 1)]
    f = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            f += [(a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)]
    return v, f
v, f = grid(20, 1.5)
with open(tmp + "/plane_a.ply", "w") as o:
    o.write("ply\nformat ascii 1.0\nelement vertex %d\nproperty float x\nproperty float y\n"
            "property float z\nelement face %d\nproperty list uchar int vertex_indices\n"
            "end_header\n" % (len(v), len(f)))
    o.writelines("%.6f %.6f %.6f\n" % p for p in v)
    o.writelines("3 %d %d %d\n" % t for t in f)
v, f = grid(10, 1.505)
with open(tmp + "/plane_b.obj", "w") as o:
    o.writelines("v %.6f %.6f %.6f\n" % p for p in v)
    o.writelines("f %d %d %d\n" % (t[0] + 1, t[1] + 1, t[2] + 1) for t in f)
with open(tmp + "/points.ply", "w") as o:
    o.write("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
            "property float z\nend_header\n0 0 1\n")
with open(tmp + "/broken.ply", "w") as o:
    o.write("not a mesh\n")
with open(tmp + "/line.obj", "w") as o:  # one triangle with its corners on a line
    o.write("v 0 0 1\nv 1 0 1\nv 2 0 1\nf 1 2 3\n")
PY
MA="$TMP/plane_a.ply"
MB="$TMP/plane_b.obj"
check "mesh-distance table" bash -c "'$BIN' --quiet mesh-distance '$MA' '$MB' > '$TMP/md.txt'"
check "mesh-distance A -> B row" grep -Eq "^A -> B +441 +5\.00 +5\.00 +5\.00 +5\.00 +5\.00 +0\.0 %" "$TMP/md.txt"
check "mesh-distance B -> A row" grep -Eq "^B -> A +121 +5\.00 +5\.00 " "$TMP/md.txt"
check "mesh-distance time" grep -Eq "^time [0-9.]+ s" "$TMP/md.txt"
check "mesh-distance json" bash -c "'$BIN' --quiet mesh-distance --json --samples 2000 --beyond-mm 4 '$MA' '$MB' > '$TMP/md.json'"
check "mesh-distance json figures" python3 -c "
import json; d = json.load(open('$TMP/md.json'))
for k in ['a_to_b', 'b_to_a']:
    s = d[k]
    assert s['points'] == 2000 and s['outliers'] == 0, s
    assert all(abs(s[m] - 5.0) < 0.01 for m in ['mean_mm', 'median_mm', 'p95_mm', 'rms_mm']), s
    assert s['share_beyond'] == 1.0, s
assert d['points'] == 'area samples' and d['beyond_mm'] == 4 and d['seconds'] >= 0"
check "mesh-distance outliers" bash -c "'$BIN' --quiet mesh-distance --json --max-distance-mm 4 '$MA' '$MB' | python3 -c \"
import json, sys; s = json.load(sys.stdin)['a_to_b']; assert s['outliers'] == 441 and s['points'] == 0, s\""
check "mesh-distance heat-map" bash -c "'$BIN' --quiet mesh-distance '$MA' '$MB' --out '$TMP/heat' --heat-max-mm 10 > '$TMP/mdh.txt'"
check "mesh-distance prints what it wrote" bash -c "grep -q '^wrote $TMP/heat.ply' '$TMP/mdh.txt' && grep -q '^wrote $TMP/heat.png' '$TMP/mdh.txt'"
check "mesh-distance heat-map files" python3 -c "
import struct
ply = open('$TMP/heat.ply', 'rb').read()
assert ply.startswith(b'ply\nformat binary_little_endian') and b'element vertex 441' in ply and b'property uchar red' in ply
# 5 mm on a 0-10 mm scale: the middle of the colour map, for every vertex.
header = ply.index(b'end_header\n') + len(b'end_header\n')
colors = {ply[header + 15 * i + 12: header + 15 * i + 15] for i in range(441)}
assert len(colors) == 1, colors
png = open('$TMP/heat.png', 'rb').read()
assert png[:8] == b'\x89PNG\r\n\x1a\n'
w, h = struct.unpack('>II', png[16:24])
assert w > 640 and h > 480, (w, h)"
expect_error "mesh-distance no overwrite" "heat.ply already exists; pass --force" mesh-distance "$MA" "$MB" --out "$TMP/heat"
check "mesh-distance force" bash -c "'$BIN' --quiet mesh-distance --force '$MA' '$MB' --out '$TMP/heat' >/dev/null"
expect_error "mesh-distance missing mesh" "nope.ply: no such mesh file" mesh-distance "$MA" "$TMP/nope.ply" --out "$TMP/heat2"
expect_error "mesh-distance unreadable mesh" "broken.ply: not a mesh file Open3D can read .*RPly" mesh-distance "$TMP/broken.ply" "$MB" --out "$TMP/heat2"
expect_error "mesh-distance no triangles" "points.ply: the mesh has no triangles" mesh-distance "$MA" "$TMP/points.ply" --out "$TMP/heat2"
expect_error "mesh-distance zero area" "line.obj: the mesh's triangles have no area" mesh-distance "$TMP/line.obj" "$MB" --out "$TMP/heat2"
expect_error "mesh-distance bad heat scale" "--heat-max-mm: must be > 0" mesh-distance "$MA" "$MB" --heat-max-mm 0 --out "$TMP/heat2"
expect_error "mesh-distance missing out folder" "--out .*nodir/heat: folder .*nodir does not exist" mesh-distance "$MA" "$MB" --out "$TMP/nodir/heat"
check "no heat-map after refusals" test ! -e "$TMP/heat2.ply" -a ! -e "$TMP/heat2.png"
# fuse: TSDF fusion of the shipped Open3D sample (5 real frames, with Open3D's own
# trajectory.log). Tracked, given poses (.log, then the TUM file fuse wrote), static with
# masks; the tracked poses agree with trajectory.log; then the refusals, which leave nothing.
FUSE="--max-depth 1.6 --voxel-mm 8"
check "fuse tracked" bash -c "'$BIN' --quiet fuse --in '$SAMPLE' $FUSE --out '$TMP/fused.ply' > '$TMP/fuse.txt'"
check "fuse summary" grep -Eq "^fused 5 of 5 frames \(tracked\), voxel 8.0 mm, truncation 40.0 mm, [0-9]+ triangles in [0-9.]+ s; tracking \(fitness/RMSE mm\): 0 ref 1 [0-9.]+/[0-9.]+ ok .* \(5/5 converged\)$" "$TMP/fuse.txt"
check "fuse prints the outputs" bash -c "grep -q '^wrote $TMP/fused.ply$' '$TMP/fuse.txt' && grep -q '^wrote $TMP/fused_poses.txt$' '$TMP/fuse.txt' && grep -q '^wrote $TMP/fused.png$' '$TMP/fuse.txt'"
check "fuse renders the mesh from the first camera" python3 -c "
import struct
b = open('$TMP/fused.png', 'rb').read(32)
assert b[:8] == b'\\x89PNG\\r\\n\\x1a\\n', b[:8]
w, h = struct.unpack('>II', b[16:24])
assert (w, h) == (640, 480), (w, h)"
check "fuse writes a coloured binary PLY" python3 -c "
h = open('$TMP/fused.ply', 'rb').read(600).split(b'end_header')[0].decode()
assert 'format binary_little_endian 1.0' in h and 'property uchar red' in h, h
faces = int(h.split('element face ')[1].split()[0]); assert faces > 20000, faces"
check "fuse tracks like trajectory.log" python3 -c "
import math
def mat(q, t):
    x, y, z, w = q
    return [[1-2*(y*y+z*z), 2*(x*y-z*w), 2*(x*z+y*w), t[0]], [2*(x*y+z*w), 1-2*(x*x+z*z), 2*(y*z-x*w), t[1]],
            [2*(x*z-y*w), 2*(y*z+x*w), 1-2*(x*x+y*y), t[2]], [0, 0, 0, 1]]
def inv(m):
    r = [[m[j][i] for j in range(3)] for i in range(3)]
    t = [-sum(r[i][k] * m[k][3] for k in range(3)) for i in range(3)]
    return [r[i] + [t[i]] for i in range(3)] + [[0, 0, 0, 1]]
def mul(a, b): return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]
rows = [l.split() for l in open('$SAMPLE/trajectory.log') if l.strip()]
log = [[[float(v) for v in rows[5*k+1+r]] for r in range(4)] for k in range(len(rows) // 5)]
tum = [[float(v) for v in l.split()] for l in open('$TMP/fused_poses.txt') if not l.startswith('#')]
assert len(tum) == len(log) == 5
for k in range(5):
    truth = mul(inv(log[0]), log[k]); got = mat(tum[k][4:8], tum[k][1:4])
    d = mul(inv(truth), got)
    angle = math.degrees(math.acos(max(-1, min(1, (d[0][0] + d[1][1] + d[2][2] - 1) / 2))))
    shift = math.sqrt(sum(d[i][3] ** 2 for i in range(3)))
    assert angle < 1.0 and shift < 0.02, (k, angle, shift)"
check "fuse with an Open3D .log" bash -c "'$BIN' --quiet fuse --in '$SAMPLE' $FUSE --poses '$SAMPLE/trajectory.log' --out '$TMP/given.ply' | grep -Eq '^fused 5 of 5 frames \(given poses\), voxel 8.0 mm, truncation 40.0 mm, [0-9]+ triangles in [0-9.]+ s$'"
check "fuse with its own TUM poses, 3 frames" bash -c "'$BIN' --quiet fuse --in '$SAMPLE' $FUSE --poses '$TMP/fused_poses.txt' --frames 3 --out '$TMP/tum.ply' | grep -q '^fused 3 of 5 frames (given poses)'"
check "fuse --frames 3 writes 3 poses" test "$(grep -vc '^#' "$TMP/tum_poses.txt")" = 3
# Masks named like the depth files: the left half of each frame, tracked as a moving subject.
mkdir -p "$TMP/masks"
python3 -c "
import struct, zlib
def chunk(kind, data): return struct.pack('>I', len(data)) + kind + data + struct.pack('>I', zlib.crc32(kind + data) & 0xffffffff)
row = b'\x00' + b'\xff' * 320 + b'\x00' * 320
png = b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', 640, 480, 8, 0, 0, 0, 0)) + chunk(b'IDAT', zlib.compress(row * 480)) + chunk(b'IEND', b'')
for i in range(5): open('$TMP/masks/%05d.png' % i, 'wb').write(png)"
check "fuse --static with masks" bash -c "'$BIN' --quiet fuse --in '$SAMPLE' $FUSE --static --mask-dir '$TMP/masks' --out '$TMP/static.ply' | grep -Eq '^fused 5 of 5 frames \(static camera\).*\(5/5 converged\)$'"
check "masked mesh is smaller" python3 -c "
def faces(p):
    h = open(p, 'rb').read(600).split(b'end_header')[0].decode(); return int(h.split('element face ')[1].split()[0])
assert faces('$TMP/static.ply') < 0.8 * faces('$TMP/fused.ply'), (faces('$TMP/static.ply'), faces('$TMP/fused.ply'))"
printf '0 0 0 0 0 0 0 1\n0.01 0 0 0 0 0 0 1\n' >"$TMP/short_poses.txt"
expect_error "fuse poses do not cover a frame" "short_poses.txt: no pose for frame 2 at 0.0666666666666666[0-9]* s \(the trajectory covers 0-0.01 s; --pose-max-gap 0.05 s\)" fuse --in "$SAMPLE" --poses "$TMP/short_poses.txt" --out "$TMP/f.ply"
expect_error "fuse missing recording" "nothing-here" fuse --in "$TMP/nothing-here" --out "$TMP/f.ply"
expect_error "fuse static without masks" "--static: needs --mask-dir DIR" fuse --in "$SAMPLE" --static --out "$TMP/f.ply"
expect_error "fuse two pose modes" "--poses, --track and --static: pass one of them" fuse --in "$SAMPLE" --track --static --mask-dir "$TMP/masks" --out "$TMP/f.ply"
expect_error "fuse nothing in range" "the first fused frame \(t = 0 s\) has no depth within 50-60 m" fuse --in "$SAMPLE" --min-depth 50 --max-depth 60 --out "$TMP/f.ply"
expect_error "fuse empty mesh" "the fused mesh is empty: no frame has depth within 50-60 m" fuse --in "$SAMPLE" --poses "$SAMPLE/trajectory.log" --min-depth 50 --max-depth 60 --out "$TMP/f.ply"
mkdir -p "$TMP/nomasks"
expect_error "fuse missing mask" "nomasks: no mask for frame 0 \(expected 00000.png\)" fuse --in "$SAMPLE" --mask-dir "$TMP/nomasks" --out "$TMP/f.ply"
printf '0 0\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n' >"$TMP/bad.log"
expect_error "fuse bad pose file" "bad.log line 1: expected the metadata line \"i j n\" \(3 integers\), found 2 fields" fuse --in "$SAMPLE" --poses "$TMP/bad.log" --out "$TMP/f.ply"
expect_error "fuse no overwrite" "fused.ply already exists; pass --force" fuse --in "$SAMPLE" --out "$TMP/fused.ply"
check "no fuse output after refusals" test ! -e "$TMP/f.ply" -a ! -e "$TMP/f_poses.txt" -a ! -e "$TMP/f.png"
check "fuse --force replaces" bash -c "'$BIN' --quiet fuse --force --in '$SAMPLE' $FUSE --frames 2 --out '$TMP/fused.ply' | grep -q '^fused 2 of 5'"

echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
