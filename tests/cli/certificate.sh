# The recalibration certificate from the command line: a good simulated recording (4 s at 60 Hz,
# long enough for held-out blocks of 1 s) is ok (exit 0);
# the same recording with one camera's fy 20 % wrong in the detections header is
# written but failed (exit 3, reason on the last stderr line, verdict in summary.json).
source "$(dirname "$0")/lib.bash"
"$MCTRACK" simulate --preset rig3 --frames 240 --seed 5 --corners exact --corner-noise 0.2 \
  --no-images --out "$WORK/s" >/dev/null
"$MCTRACK" recalibrate "$WORK/s/detections.jsonl" --out "$WORK/good" > "$WORK/good.txt"
grep -q "^certificate: ok" "$WORK/good.txt" || fail "good recording not ok: $(cat "$WORK/good.txt")"
check_json "$WORK/good/summary.json" 'j["certificate"]["verdict"] == "ok" and j["certificate"]["held_out"]["done"]' "good: ok"
python3 - "$WORK/s/detections.jsonl" "$WORK/bad.jsonl" <<'PY'
import json, sys
lines = open(sys.argv[1]).read().split("\n")
h = json.loads(lines[0])
K = h["cameras"][1]["K"]
K[1] *= 1.2  # fy of cam1: an aspect error (fx, fy both off is absorbed by the distance)
lines[0] = json.dumps(h)
open(sys.argv[2], "w").write("\n".join(lines))
PY
rc=0
"$MCTRACK" recalibrate "$WORK/bad.jsonl" --out "$WORK/bad" > "$WORK/bad.txt" 2> "$WORK/bad.err" || rc=$?
[ $rc -eq 3 ] || fail "bad intrinsics: exit $rc, want 3: $(cat "$WORK/bad.txt" "$WORK/bad.err")"
tail -n 1 "$WORK/bad.err" | grep -q "^mctrack recalibrate: certificate failed: " || fail "stderr: $(cat "$WORK/bad.err")"
[ -f "$WORK/bad/calibration.yaml" ] || fail "a failed certificate must still write the outputs"
check_json "$WORK/bad/summary.json" 'j["certificate"]["verdict"] == "failed" and len(j["certificate"]["record_next"]) > 0' "bad intrinsics: failed"
# --measured: marker 0's side measured 1 % larger than the nominal one scales every length.
SIDE=$(python3 -c 'import json,sys; print(json.loads(open(sys.argv[1]).readline())["marker_size"])' "$WORK/s/detections.jsonl")
M=$(python3 -c "print($SIDE * 1.01)")
expect_fail "--measured '0-0:0.1'" "$MCTRACK" recalibrate "$WORK/s/detections.jsonl" --out "$WORK/m" --measured 0-0:0.1
[ ! -e "$WORK/m" ] || fail "a bad --measured must be refused before any output"
"$MCTRACK" recalibrate "$WORK/s/detections.jsonl" --out "$WORK/m" --measured "0:$M" --no-held-out > "$WORK/m.txt"
grep -q "scale from --measured 0:" "$WORK/m.txt" || fail "scale not printed"
check_json "$WORK/m/summary.json" 'abs(j["certificate"]["scale"]["factor"] - 1.01) < 1e-9 and j["certificate"]["scale"]["source"] == "measured"' "--measured: x1.01"
"$MCTRACK" recalibrate --help | grep "3 written but the certificate says failed" >/dev/null || fail "--help lacks the exit codes"
echo PASS
