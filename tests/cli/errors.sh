# Bad input: a non-zero exit with a one-line reason naming what is wrong; nothing half-written.
source "$(dirname "$0")/lib.bash"
"$MCTRACK" simulate --preset rig3 --frames 20 --out "$WORK/s" >/dev/null
expect_fail "nosuch" "$MCTRACK" simulate --preset nosuch --out "$WORK/x"
expect_fail "dictionary" "$MCTRACK" detect "$WORK/s/images" --dictionary DICT_9X9_1 --marker-size 0.04 --out "$WORK/d.jsonl"
expect_fail "marker-size" "$MCTRACK" detect "$WORK/s/images" --dictionary DICT_4X4_50 --marker-size -1 --out "$WORK/d.jsonl"
expect_fail "--dictionary" "$MCTRACK" recalibrate "$WORK/s/images" --out "$WORK/c"
# A broken calib.xml is named.
cp -r "$WORK/s/images" "$WORK/bad"
echo "<opencv_storage><image_width>abc" > "$WORK/bad/1/calib.xml"
expect_fail "1/calib.xml" "$MCTRACK" detect "$WORK/bad" --dictionary DICT_4X4_50 --marker-size 0.04 --out "$WORK/d.jsonl"
rm "$WORK/bad/2/calib.xml"
expect_fail "calib.xml" "$MCTRACK" recalibrate "$WORK/bad" --dictionary DICT_4X4_50 --marker-size 0.04 --out "$WORK/c"
# A malformed JSON line is named by its line number.
head -n 5 "$WORK/s/detections.jsonl" > "$WORK/broken.jsonl"
echo '{"frame": 99, "t_ns": 1, "cameras": {"cam0": [{"id": 1, "corners": [[1,2],[3' >> "$WORK/broken.jsonl"
expect_fail "broken.jsonl:6" "$MCTRACK" recalibrate "$WORK/broken.jsonl" --out "$WORK/c"
# A failed recalibration leaves an existing calibration untouched, and no temp file behind.
mkdir -p "$WORK/keep" && echo "previous" > "$WORK/keep/calibration.yaml"
expect_fail "--overwrite" "$MCTRACK" recalibrate "$WORK/s/detections.jsonl" --out "$WORK/keep"
expect_fail "broken.jsonl:6" "$MCTRACK" recalibrate "$WORK/broken.jsonl" --out "$WORK/keep" --overwrite
[ "$(cat "$WORK/keep/calibration.yaml")" = previous ] || fail "calibration.yaml was touched"
[ -z "$(ls "$WORK/keep" | grep -v '^calibration.yaml$')" ] || fail "left files: $(ls "$WORK/keep")"
[ "$(ls -A "$WORK" | grep -c partial)" = 0 ] || fail "staging left: $(ls -A "$WORK")"
# A camera that never sees the object: the error names it.
python3 - "$WORK/s/detections.jsonl" "$WORK/blind.jsonl" <<'PY'
import json, sys
lines = open(sys.argv[1]).read().splitlines()
out = [lines[0]]
for l in lines[1:]:
    f = json.loads(l); f["cameras"]["cam2"] = []; out.append(json.dumps(f))
open(sys.argv[2], "w").write("\n".join(out) + "\n")
PY
expect_fail "cam2" "$MCTRACK" recalibrate "$WORK/blind.jsonl" --out "$WORK/c"
# Usage errors exit 2.
rc=0; "$MCTRACK" recalibrate 2>/dev/null || rc=$?; [ $rc -eq 2 ] || fail "usage error exit $rc"
"$MCTRACK" --help | grep recalibrate >/dev/null || fail "--help lists no subcommands"
echo PASS
