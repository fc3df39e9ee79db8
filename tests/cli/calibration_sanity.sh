# Physical sanity of a calibration, one validator (config/calibration_validate.h) for every
# reader: `mctrackd --check-config` and `mctrack report` refuse a calibration whose values are
# finite and well-formed but physically impossible, with one line naming the key path.
# (The SIGHUP reload of such a file: tests/cli/daemon_start_stop.sh.)
source "$(dirname "$0")/lib.bash"
daemon_rig3
GOOD=$WORK/s/gt/calibration.yaml

# mutate OUT FIELD VALUE [camera=I | marker=I]: a copy of the good calibration with FIELD of
# camera I (or marker I of the object) replaced by VALUE.
mutate() {
  python3 - "$GOOD" "$@" <<'PY'
import re, sys
src, out, field, value, where = sys.argv[1:6]
kind, index = where.split("=")
lines = open(src).read().split("\n")
start = "  - id: " if kind == "camera" else "      - id: "
blocks = [i for i, l in enumerate(lines) if l.startswith(start)]
i = blocks[int(index)]
j = i + 1 if field != "id" else i
while not re.match(r"\s*(- )?" + field + ":", lines[j]):
    j += 1
lines[j] = re.sub(field + r":.*", field + ": " + value, lines[j])
open(out, "w").write("\n".join(lines))
PY
}
config_for() {  # config_for CAL -> prints a daemon config file using CAL
  local f=$WORK/cfg.$RANDOM.yaml
  {
    echo "calibration: $1"
    echo 'lcm: {url: "memq://"}'
    echo "cameras:"
    for c in cam0 cam1 cam2; do echo "  - {id: $c, backend: sim, params: {preset: rig3}}"; done
  } > "$f"
  echo "$f"
}
# refused "KEY && WHAT" FIELD VALUE WHERE: --check-config and report both refuse the mutation
# with one line holding KEY (the camera or marker) and WHAT (the key path's tail and the reason;
# the intrinsics are checked as the camera is read, so their line names the camera first).
n=0
refused() {
  local key=${1%% && *} want=${1#* && } cal=$WORK/bad$n.yaml rc=0 err last
  n=$((n + 1))
  mutate "$cal" "$2" "$3" "$4"
  err=$("$D" --check-config "$(config_for "$cal")" 2>&1 >/dev/null) || rc=$?
  last=$(printf '%s\n' "$err" | tail -n 1)
  [ "$rc" -eq 1 ] || fail "--check-config accepted $2: $3 ($4): exit $rc: $err"
  in_text "$last" -qE '^mctrackd: error: ' || fail "unclear error: $last"
  in_text "$last" -qF -- "$key" || fail "--check-config error lacks '$key': $last"
  in_text "$last" -qF -- "$want" || fail "--check-config error lacks '$want': $last"
  echo "ok: $last"
  mkdir -p "$WORK/r$n" && cp "$cal" "$WORK/r$n/calibration.yaml" && cp "$WORK/s/gt/trajectory.csv" "$WORK/r$n/"
  expect_fail "$want" "$MCTRACK" report "$WORK/r$n" --truth "$WORK/s/gt"
}
"$D" --check-config "$(config_for "$GOOD")" | grep "OK: 3 cameras" >/dev/null || fail "good calibration refused"
"$MCTRACK" report "$WORK/s/gt" --truth "$WORK/s/gt" >/dev/null || fail "report refused the good calibration"
# Cameras: distance, coincidence, orientation, intrinsics, distortion.
refused "cameras[2] && cameras[2].rig_from_camera.t: 1e+308 m from the reference camera (limit 1000 m)" \
  rig_from_camera "{q: [1.0, 0.0, 0.0, 0.0], t: [1e308, 0.0, 0.0]}" camera=2
refused "cameras[1] && cameras[1].rig_from_camera.t: 1500 m from the reference camera" \
  rig_from_camera "{q: [1.0, 0.0, 0.0, 0.0], t: [0.0, 1500.0, 0.0]}" camera=1
refused "cameras[2] && cameras[2].rig_from_camera.t: camera 'cam2' is 0 m from camera 'cam1'" \
  rig_from_camera "$(grep -A6 'id: cam1' "$GOOD" | grep -o '{q:.*}')" camera=2
refused "cameras[1] && cameras[1].rig_from_camera" rig_from_camera "{q: [2.0, 0.0, 0.0, 0.0], t: [1.0, 0.0, 0.0]}" camera=1
refused "cameras[1] && dist[0] (k1): 1e+10 is outside +-1000 for pinhole-radtan" dist "[1e10, 0.0, 0.0, 0.0, 0.0]" camera=1
refused "cameras[0] && dist[4] (k3): -5000 is outside" dist "[0.0, 0.0, 0.0, 0.0, -5000.0]" camera=0
refused "cameras[2] && dist[3] (p2): 3 is outside +-1" dist "[0.0, 0.0, 0.0, 3.0, 0.0]" camera=2
refused "cameras[1] && K: focal length 1 px is implausible for a 640x480 image" K "[1.0, 1.0, 320.0, 240.0]" camera=1
refused "cameras[1] && K: focal length 1e+07 px" K "[1e7, 1e7, 320.0, 240.0]" camera=1
refused "cameras[0] && K: fy / fx = 10" K "[500.0, 5000.0, 320.0, 240.0]" camera=0
refused "cameras[2] && K: principal point (320, -5) px is outside the 640x480 image" K "[500.0, 500.0, 320.0, -5.0]" camera=2
refused "cameras[1] && K: principal point (9000, 240)" K "[500.0, 500.0, 9000.0, 240.0]" camera=1
# Markers: size, distance from the reference marker, coincidence.
refused "objects[0].markers[1] && objects[0].markers[1].size: 50 m (limit 10 m)" size 50.0 marker=1
refused "objects[0].markers[2] && objects[0].markers[2].object_from_marker.t: 1e+06 m from the reference marker (limit 100 m)" \
  object_from_marker "{q: [1.0, 0.0, 0.0, 0.0], t: [1e6, 0.0, 0.0]}" marker=2
refused "objects[0].markers[1] && objects[0].markers[1].object_from_marker: marker 1 coincides with marker 0" \
  object_from_marker "{q: [1.0, 0.0, 0.0, 0.0], t: [0.001, 0.0, 0.0]}" marker=1
# Back to back on a 3 mm board (facing away from each other): a real two-sided target, accepted.
mutate "$WORK/twosided.yaml" object_from_marker "{q: [0.0, 1.0, 0.0, 0.0], t: [0.0, 0.0, -0.003]}" marker=1
"$D" --check-config "$(config_for "$WORK/twosided.yaml")" | grep "OK: 3 cameras" >/dev/null ||
  fail "a marker back to back with the reference marker was refused"
# Fisheye bounds are the fisheye model's.
python3 - "$GOOD" "$WORK/fish.yaml" <<'PY'
import sys
s = open(sys.argv[1]).read().split("\n")
i = next(k for k, l in enumerate(s) if l.startswith("  - id: cam1"))
s[i + 3] = "    model: fisheye-equidistant"
s[i + 5] = "    dist: [0.0, 250.0, 0.0, 0.0]"
open(sys.argv[2], "w").write("\n".join(s))
PY
err=$("$D" --check-config "$(config_for "$WORK/fish.yaml")" 2>&1) && fail "fisheye k2 = 250 accepted"
in_text "$err" -qF "cameras[1]" || fail "fisheye bound: $err"
in_text "$err" -qF "dist[1] (k2): 250 is outside +-100 for fisheye-equidistant" ||
  fail "fisheye bound: $err"
echo "ok: $err"
# The same intrinsics check holds for every camera model read, e.g. a detections header: a
# recalibration refuses k1 = 1e10 at once instead of solving with it.
python3 - "$WORK/s/detections.jsonl" "$WORK/det_bad.jsonl" <<'PY'
import json, sys
lines = open(sys.argv[1]).read().split("\n")
h = json.loads(lines[0])
h["cameras"][1]["dist"][0] = 1e10
lines[0] = json.dumps(h)
open(sys.argv[2], "w").write("\n".join(lines))
PY
expect_fail "camera 'cam1': dist[0] (k1): 1e+10 is outside +-1000" \
  "$MCTRACK" recalibrate "$WORK/det_bad.jsonl" --out "$WORK/cal_bad"
[ ! -e "$WORK/cal_bad/calibration.yaml" ] || fail "a calibration was written from k1 = 1e10"
echo PASS
