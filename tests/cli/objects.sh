# Several objects (issue 11 item 7) from the command line, on the simulator's tools3 preset (3
# tools moving independently, exact corners, no images: seconds): recalibrate --objects maps two
# into one calibration, each within 0.1 mm (configuration) of the truth; without --objects the
# three are found by their rigid motion; add-object appends the third to the two-object
# calibration with the rig fixed, and refuses a marker already on another object; a
# single-object session keeps the single-object path (certificate printed, no grouping note);
# mctrackd tracks all three from the merged calibration.
source "$(dirname "$0")/lib.bash"
"$MCTRACK" simulate --preset tools3 --frames 240 --seed 5 --corners exact --corner-noise 0.2 \
  --no-images --out "$WORK/s" >/dev/null 2>&1
D="$WORK/s/detections.jsonl"
# The service's config: the calibration it tracks from, installed into by --install; the sim
# backend of the same preset and seed (15 preloaded frame sets cycled at 15 Hz: the
# service shares the 2 cores with the mapping that add-object and recalibrate do while it runs).
ETC=$WORK/etc
CAL=$ETC/calibration.yaml
mkdir "$ETC"
{
  echo "calibration: calibration.yaml"
  echo "lcm: {url: \"udpm://239.255.76.67:7667?ttl=0\"}"
  echo "cameras:"
  for c in cam0 cam1 cam2 cam3 cam4; do
    echo "  - {id: $c, backend: sim, params: {preset: tools3, fps: 15, preload_frames: 15, seed: 5}}"
  done
} > "$ETC/mctrackd.yaml"
INST=(--install --config "$ETC/mctrackd.yaml")
"$MCTRACK" recalibrate "$D" --objects "tool1:0-7,tool2:10-17" --out "$WORK/two" "${INST[@]}" \
  --no-reload > "$WORK/two.txt" 2>&1 || fail "two objects: $(cat "$WORK/two.txt")"
grep -q "^objects: 2 " "$WORK/two.txt" || fail "two objects: $(cat "$WORK/two.txt")"
grep -q "first install: its own rig frame" "$WORK/two.txt" || fail "first install: $(tail -3 "$WORK/two.txt")"
cmp -s "$CAL" "$WORK/two/calibration.yaml" || fail "installed != written"
check_json "$WORK/two/summary.json" 'len(j["objects"]) == 2 and j["objects"][1]["markers"] == list(range(10, 18)) and j["final_rms_px"] < 0.4' "two objects"
check_json "$WORK/two/summary.json" 'all(o["certificate"]["verdict"] == "ok" and o["certificate"]["held_out"]["done"] for o in j["objects"]) and j["certificate"]["verdict"] == "ok"' "two objects: each certified ok"
# One camera's fy 20 % wrong (cli.certificate's fault): written, each object's certificate
# failed, exit 3 with the object named on the last stderr line.
python3 - "$D" "$WORK/bad.jsonl" <<'PY'
import json, sys
lines = open(sys.argv[1]).read().split("\n")
h = json.loads(lines[0])
h["cameras"][1]["K"][1] *= 1.2
lines[0] = json.dumps(h)
open(sys.argv[2], "w").write("\n".join(lines))
PY
rc=0
"$MCTRACK" recalibrate "$WORK/bad.jsonl" --objects "tool1:0-7,tool2:10-17" --out "$WORK/badcal" --no-held-out > /dev/null 2> "$WORK/bad.err" || rc=$?
[ $rc -eq 3 ] || fail "bad intrinsics: exit $rc, want 3: $(cat "$WORK/bad.err")"
tail -n 1 "$WORK/bad.err" | grep -q "^mctrack recalibrate: certificate failed for object tool" || fail "stderr: $(tail -n 2 "$WORK/bad.err")"
check_json "$WORK/badcal/summary.json" 'j["certificate"]["verdict"] == "failed" and j["certificate"]["object"] in ("tool1", "tool2")' "bad intrinsics: failed"
"$MCTRACK" report "$WORK/two" --truth "$WORK/s/gt" --json > "$WORK/two.json"
python3 - "$WORK/two.json" <<'PY' || fail "two objects: accuracy"
import json, sys
a = json.load(open(sys.argv[1]))
assert [o["object"] for o in a] == ["tool1", "tool2"], a
for o in a:
    acc = o["accuracy"]
    print(o["object"], acc)
    assert acc["markers"] == 8 and acc["configuration_mm"] < 0.1 and acc["camera_translation_mm"] < 1.0, o
PY
# Automatic grouping: the three tools, named object1..3.
"$MCTRACK" recalibrate "$D" --out "$WORK/auto" > "$WORK/auto.txt" 2>&1 || fail "auto: $(cat "$WORK/auto.txt")"
grep -q "do not move rigidly together" "$WORK/auto.txt" || fail "auto: no grouping note"
check_json "$WORK/auto/summary.json" '[o["markers"] for o in j["objects"]] == [list(range(0, 8)), list(range(10, 18)), list(range(20, 28))]' "auto: three groups"
# The same at 120 frame sets (the session's first half): the relative rotation of two markers on
# different faces of a small tool is judged against its own measurement noise, so no marker of
# a tool is split off or left out (a fixed 8 deg limit split tool1 into {0,1,3,5,6,7} + {2,4}).
head -n 121 "$D" > "$WORK/half.jsonl"
"$MCTRACK" recalibrate "$WORK/half.jsonl" --out "$WORK/half" --no-held-out > "$WORK/half.txt" 2>&1 ||
  fail "auto, 120 sets: $(tail -3 "$WORK/half.txt")"
! grep -q "left out" "$WORK/half.txt" || fail "auto, 120 sets: $(grep "left out" "$WORK/half.txt")"
check_json "$WORK/half/summary.json" '[o["markers"] for o in j["objects"]] == [list(range(0, 8)), list(range(10, 18)), list(range(20, 28))]' "auto, 120 sets: three groups"
# A listed object whose markers do not move together.
expect_fail "of object tool1 do not move rigidly together" "$MCTRACK" recalibrate "$D" --objects "tool1:0-7,10-17" --out "$WORK/bad"
expect_fail "marker 7 is listed on both tool1 and tool2" "$MCTRACK" recalibrate "$D" --objects "tool1:0-7,tool2:7-17" --out "$WORK/bad"
expect_fail "tool2 lists fewer than 2 markers" "$MCTRACK" recalibrate "$D" --objects "tool1:0-7,tool2:10" --out "$WORK/bad"
[ ! -e "$WORK/bad" ] || fail "a refused --objects wrote output"
# The reference camera cam0 moved 10 mm / 1 deg; a session of tool1 and tool2 only (two.yaml: the
# session's scene without tool3, so that the cameras' intrinsics are the session's, which a
# preset draws from its seed), grouped automatically: each group takes its installed object's
# id, cam0 is found moved and the others kept, each object compared per marker, the installed
# frame kept.
python3 - "$WORK/s/scene.yaml" "$WORK/two.yaml" <<'PY'
import re, sys
s = open(sys.argv[1]).read()
m = re.search(r"^  - id: tool3\n(?:    .*\n|      .*\n)*", s, re.M)
assert m, "no tool3 in the scene"
open(sys.argv[2], "w").write(s[:m.start()] + s[m.end():])
PY
"$MCTRACK" simulate --scene "$WORK/two.yaml" --frames 120 --seed 7 --corners exact --corner-noise 0.2 \
  --no-images --out "$WORK/c" >/dev/null 2>&1 || fail "simulate two"
python3 "$SRC/tests/cli/move_camera.py" "$WORK/two.yaml" "$WORK/moved.yaml" 0 10 1
"$MCTRACK" simulate --scene "$WORK/moved.yaml" --frames 120 --seed 6 --corners exact \
  --corner-noise 0.2 --no-images --out "$WORK/b" >/dev/null 2>&1 || fail "simulate moved"
"$MCTRACK" recalibrate "$WORK/b/detections.jsonl" "${INST[@]}" --no-reload --no-held-out \
  --out "$WORK/bcal" > "$WORK/b.txt" 2>&1 || fail "moved install: $(tail -5 "$WORK/b.txt")"
sed -n '/^cameras against/,/^installed/p' "$WORK/b.txt" | grep -v "^  marker"
grep -q "^object object1 is the installed tool1 (8 of its 8 markers): named tool1$" "$WORK/b.txt" \
  && grep -q "^object object2 is the installed tool2 (8 of its 8 markers): named tool2$" "$WORK/b.txt" ||
  fail "not named after the installed"
grep -qE "^cam0 moved (9|10)\.[0-9] mm, (0\.9|1\.0)[0-9] deg$" "$WORK/b.txt" || fail "cam0 not reported moved"
[ "$(grep -cE "^  cam[1-4] +kept " "$WORK/b.txt")" = 4 ] || fail "cam1-4 not kept"
grep -qE "^object tool1: 8 markers in both, 0 moved" "$WORK/b.txt" && grep -qE "^  marker 17 +kept " "$WORK/b.txt" \
  || fail "no per-object, per-marker comparison"
grep -q "in the installed rig frame); previous kept as $CAL.prev" "$WORK/b.txt" || fail "install line"
"$MCTRACK" report "$WORK/bcal" --truth "$WORK/b/gt" --json > "$WORK/b.json"
python3 -c 'import json, sys
a = json.load(open(sys.argv[1]))
print("moved:", [(o["object"], round(o["accuracy"]["configuration_mm"], 4)) for o in a])
sys.exit(not ([o["object"] for o in a] == ["tool1", "tool2"] and all(o["accuracy"]["configuration_mm"] < 0.1 for o in a)))' "$WORK/b.json" || fail "moved: objects"
# Rollback: the two-object calibration byte for byte.
"$MCTRACK" rollback --config "$ETC/mctrackd.yaml" --no-reload > /dev/null || fail "rollback"
cmp -s "$CAL" "$WORK/two/calibration.yaml" || fail "rollback did not restore the two objects"
# A listed object holding an installed object's marker (tool2 not listed): refused at once.
cp "$CAL" "$WORK/v1.yaml"
expect_fail "marker 10 is on both toolx (recalibrated) and tool2 (installed, not in this recalibration)" \
  "$MCTRACK" recalibrate "$D" --objects "tool1:0-7,toolx:10-17" "${INST[@]}" --no-reload
cmp -s "$CAL" "$WORK/v1.yaml" || fail "a refused install changed the file"

# add-object: the third tool onto the two-object calibration (refusals without --install).
expect_fail "marker 5 is on both tool1 (installed) and tool3" "$MCTRACK" add-object "$D" --calibration "$WORK/two/calibration.yaml" --id tool3 --markers 5,20-27 --out "$WORK/three"
expect_fail "never seen" "$MCTRACK" add-object "$D" --calibration "$WORK/two/calibration.yaml" --id tool3 --markers 40-45 --out "$WORK/three"
expect_fail "already in the installed calibration" "$MCTRACK" add-object "$D" --calibration "$WORK/two/calibration.yaml" --id tool2 --out "$WORK/three"
expect_fail "is not the installed" "$MCTRACK" add-object "$D" --calibration "$WORK/bcal/calibration.yaml" --id tool3 "${INST[@]}"

# All three live: mctrackd starts on the installed two-object calibration (poses over udpm in a
# fresh network namespace, received by `mctrack listen --csv`); add-object --install adds tool3
# and the service reloads; then a session of tool1 and tool2 (two.yaml, seed 7) is recalibrated and
# installed (simulated above): tool3, not in it, is kept as installed and the service reloads
# again. Each object's
# median error against the simulator's truth within the daemon_e2e bounds (0.5 mm, 0.2 deg).
MCTRACKD=${MCT_BUILD_DIR:?}/daemon/mctrackd
[ -x "$MCTRACKD" ] || fail "mctrackd not built: $MCTRACKD"
export MCTRACKD WORK MCTRACK ETC D
timeout 120 unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  "$MCTRACK" listen --csv "$WORK/poses.csv" --duration 100 > "$WORK/listen.txt" 2>&1 &
  l=$!
  "$MCTRACKD" --config "$ETC/mctrackd.yaml" 2> "$WORK/daemon.log" &
  d=$!
  for ((i = 0; i < 300; i++)); do
    grep -qs "ready: every camera streams" "$WORK/daemon.log" && break
    sleep 0.1
  done
  rc=0
  "$MCTRACK" add-object "$D" --id tool3 --markers 20-27 --install --config "$ETC/mctrackd.yaml"     --out "$WORK/three" > "$WORK/three.txt" 2>&1 || rc=1
  [ $rc = 0 ] && "$MCTRACK" recalibrate "$WORK/c/detections.jsonl" --install     --config "$ETC/mctrackd.yaml" --no-held-out > "$WORK/c.txt" 2>&1 || rc=$((rc + 2))
  sleep 1
  kill -TERM $d; wait $d || rc=$((rc + 4))
  sleep 0.3; kill -INT $l; wait $l || true
  exit $rc
' || fail "live: add-object $(tail -3 "$WORK/three.txt"); recalibrate $(tail -3 "$WORK/c.txt"); mctrackd $(tail -3 "$WORK/daemon.log")"
grep -q "^object tool3 certificate: ok" "$WORK/three.txt" || fail "add-object: no certificate: $(cat "$WORK/three.txt")"
for f in three c; do
  grep -q "mctrackd reports calibration [0-9a-f]* (after" "$WORK/$f.txt" || fail "$f: no reload: $(tail -3 "$WORK/$f.txt")"
done
grep -q "in the installed rig frame); previous kept" "$WORK/three.txt" || fail "add-object install line"
grep -q "^object tool3 (8 markers) is not in this recalibration: kept as installed$" "$WORK/c.txt" || fail "tool3 not kept: $(cat "$WORK/c.txt")"
grep -q "^object object2 is the installed tool2 (8 of its 8 markers): named tool2$" "$WORK/c.txt" ||
  fail "c (120 sets): tool2 not whole: $(grep -E "installed tool2|left out" "$WORK/c.txt")"
grep -q "tracking 2 objects" "$WORK/daemon.log" && [ "$(grep -c "in use from the next frame set" "$WORK/daemon.log")" = 2 ] \
  || fail "mctrackd: $(cat "$WORK/daemon.log")"
"$MCTRACK" report "$WORK/three" --truth "$WORK/s/gt" --json > "$WORK/three.json"
python3 - "$WORK/three.json" "$WORK/two/calibration.yaml" "$WORK/three/calibration.yaml" "$CAL" <<'PY' || fail "add-object: result"
import json, sys, yaml
a = json.load(open(sys.argv[1]))
assert [o["object"] for o in a] == ["tool1", "tool2", "tool3"], a
assert a[0]["accuracy"] is None and a[1]["accuracy"] is None, a  # no rows: not compared
assert a[2]["accuracy"]["configuration_mm"] < 0.1, a[2]
two, three, now = (yaml.safe_load(open(p)) for p in sys.argv[2:])
# The rig and the installed objects are kept as they were; the last install keeps tool3.
assert three["cameras"] == two["cameras"], "the rig changed"
assert three["objects"][:2] == two["objects"], "an installed object changed"
assert [o["id"] for o in now["objects"]] == ["tool1", "tool2", "tool3"], now["objects"]
assert now["objects"][2] == three["objects"][2], "tool3 changed"
print("tool3", a[2]["accuracy"])
PY
for o in tool1 tool2 tool3; do
  python3 "$SRC/tests/lcm/compare_trajectory.py" "$WORK/poses.csv" "$WORK/s/gt/trajectory.csv" \
    --period-frames 15 --objects $o --max-median-mm 0.5 --max-median-deg 0.2 --min-poses 20 \
    || fail "mctrackd: $o not tracked at the truth"
done
# A session of tool1 alone (c's detections of markers 0-7: the single-object path) installed onto
# the three objects: named tool1 after the installed one, tool2 and tool3 kept.
python3 - "$WORK/c/detections.jsonl" "$WORK/tool1.jsonl" <<'PY'
import json, sys
lines = open(sys.argv[1]).read().splitlines()
out = [lines[0]]
for line in lines[1:]:
    f = json.loads(line)
    f["cameras"] = {c: [d for d in ds if d["id"] < 8] for c, ds in f["cameras"].items()}
    out.append(json.dumps(f))
open(sys.argv[2], "w").write("\n".join(out) + "\n")
PY
"$MCTRACK" recalibrate "$WORK/tool1.jsonl" "${INST[@]}" --no-reload --no-held-out > "$WORK/one1.txt" 2>&1 ||
  fail "tool1 alone: $(tail -5 "$WORK/one1.txt")"
grep -q "^certificate: " "$WORK/one1.txt" && grep -q "^object object is the installed tool1 (8 of its 8 markers): named tool1$" "$WORK/one1.txt" \
  && grep -q "^object tool1: 8 markers in both, 0 moved" "$WORK/one1.txt" || fail "tool1 alone: $(cat "$WORK/one1.txt")"
for o in tool2 tool3; do  # c's grouping (120 sets) keeps all 8 markers of tool2
  grep -qE "^object $o \(8 markers\) is not in this recalibration: kept as installed$" "$WORK/one1.txt" || fail "$o not kept"
done
python3 -c 'import sys, yaml; sys.exit([o["id"] for o in yaml.safe_load(open(sys.argv[1]))["objects"]] != ["tool1", "tool2", "tool3"])' "$CAL" ||
  fail "installed objects: $(grep -- "- id:" "$CAL")"

# One object: the single-object path (certificate), no grouping.
"$MCTRACK" simulate --preset rig3 --frames 120 --seed 5 --corners exact --corner-noise 0.2 \
  --no-images --out "$WORK/one" >/dev/null 2>&1
"$MCTRACK" recalibrate "$WORK/one/detections.jsonl" --out "$WORK/one/r" --no-held-out > "$WORK/one.txt" 2>&1
grep -q "^certificate: " "$WORK/one.txt" || fail "single object: $(cat "$WORK/one.txt")"
! grep -q "rigidly" "$WORK/one.txt" || fail "single object grouped: $(cat "$WORK/one.txt")"
echo PASS
