# Flags that do not apply to the input kind are errors, never silently ignored (issue 12); those
# that apply take effect. recalibrate with a detections file, simulate's corner options.
source "$(dirname "$0")/lib.bash"
"$MCTRACK" simulate --preset rig3 --frames 12 --corners exact --out "$WORK/s" >/dev/null
DET=$WORK/s/detections.jsonl
# recalibrate + a detections file: invalid sizes are errors (they were ignored before).
expect_fail "--marker-size must be > 0" "$MCTRACK" recalibrate "$DET" --marker-size -1 --out "$WORK/c"
expect_fail "--marker-size must be > 0" "$MCTRACK" recalibrate "$DET" --marker-size 0 --out "$WORK/c"
expect_fail "bad --marker-sizes entry '5=0.1'" "$MCTRACK" recalibrate "$DET" --marker-sizes 5=0.1 --out "$WORK/c"
expect_fail "marker size of id 5 must be > 0" "$MCTRACK" recalibrate "$DET" --marker-sizes 5:-0.1 --out "$WORK/c"
# Entries are parsed whole (std::stod took "0.1abc" as 0.1, std::stoi "5x" as 5).
for bad in 5:0.1abc 5x:0.1 :0.1 -3:0.1 5:1e400; do
  expect_fail "bad --marker-sizes entry '$bad'" "$MCTRACK" recalibrate "$DET" --marker-sizes "$bad" --out "$WORK/c"
done
expect_fail "id 5 given twice" "$MCTRACK" recalibrate "$DET" --marker-sizes 5:0.1,5:0.2 --out "$WORK/c"
# Detection flags: the detections are already made.
expect_fail "--inverted applies to an image folder" "$MCTRACK" recalibrate "$DET" --inverted --out "$WORK/c"
expect_fail "are of dictionary" "$MCTRACK" recalibrate "$DET" --dictionary DICT_5X5_50 --out "$WORK/c"
expect_fail "are of dictionary" "$MCTRACK" recalibrate "$DET" --dictionary NOPE --out "$WORK/c"
expect_fail "max_frame_rotation_std_deg must be a number" "$MCTRACK" recalibrate "$DET" --max-frame-rotation-std nan --out "$WORK/c"
[ ! -e "$WORK/c" ] || fail "a refused run created its output"
# Sizes that apply: the file's 0.04 m, overridden by --marker-size and per id by --marker-sizes.
"$MCTRACK" recalibrate "$DET" --dictionary "$(python3 -c "import json;print(json.loads(open('$DET').readline())['dictionary'])")" \
  --out "$WORK/plain" >/dev/null
ID=$(python3 -c "import yaml;c=yaml.safe_load(open('$WORK/plain/calibration.yaml'));print(c['objects'][0]['markers'][1]['id'])")
# One marker declared 0.1 m while it is printed like the others cannot fit: the outputs are
# written, and the certificate says failed (exit 3, docs/formats.md).
rc=0
"$MCTRACK" recalibrate "$DET" --marker-size 0.05 --marker-sizes "$ID:0.1" --out "$WORK/sized" >/dev/null 2>&1 || rc=$?
[ $rc -eq 3 ] || fail "inconsistent marker sizes: exit $rc, want 3 (certificate failed)"
python3 - "$WORK/plain/calibration.yaml" "$WORK/sized/calibration.yaml" "$ID" <<'PY'
import sys, yaml
plain, sized, mid = yaml.safe_load(open(sys.argv[1])), yaml.safe_load(open(sys.argv[2])), int(sys.argv[3])
ps = {m["id"]: m["size"] for m in plain["objects"][0]["markers"]}
ss = {m["id"]: m["size"] for m in sized["objects"][0]["markers"]}
assert set(ps.values()) == {0.04}, ps
assert ss[mid] == 0.1 and all(v == 0.05 for k, v in ss.items() if k != mid), ss
print("ok: --marker-size and --marker-sizes applied to a detections file", ss)
PY
# simulate: options of --corners exact are refused with detected corners; --frames must be >= 1.
expect_fail "--corner-noise applies to --corners exact" "$MCTRACK" simulate --preset rig3 --corner-noise 1 --out "$WORK/x"
expect_fail "--max-view-angle applies to --corners exact" "$MCTRACK" simulate --preset rig3 --max-view-angle 40 --out "$WORK/x"
expect_fail "--frames must be >= 1" "$MCTRACK" simulate --preset rig3 --frames 0 --corners exact --out "$WORK/x"
# --seed applies to a scene file too (it was ignored: the file's seed was used).
"$MCTRACK" simulate --scene "$WORK/s/scene.yaml" --frames 2 --corners exact --seed 7 --out "$WORK/s7" >/dev/null
grep -q '^seed: 7$' "$WORK/s7/scene.yaml" || fail "--seed not applied to a scene file: $(grep seed "$WORK/s7/scene.yaml")"
# mctrackd: --run-for and --log-level do nothing with --check-config: a usage error (exit 2).
D=${MCT_BUILD_DIR:-$(cd "$(dirname "$MCTRACK")/.." && pwd)}/daemon/mctrackd
for extra in "--run-for 5" "--log-level bogus"; do
  rc=0; err=$("$D" --check-config "$WORK/none.yaml" $extra 2>&1) || rc=$?
  [ $rc -eq 2 ] && grep -q "apply to --config, not to --check-config" <<<"$err" \
    || fail "mctrackd --check-config $extra: exit $rc: $err"
done
echo PASS
