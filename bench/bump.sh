#!/usr/bin/env bash
# Bumped-camera detection in mctrackd (issue 11 item 3; a benchmark, not a CI test): the sim rig
# (paper-r0.9, 5 cameras 640x480 at 0.9 m, pre-rendered frames, its ground-truth calibration) at
# --fps for --duration s inside `unshare -n`, an independent subscriber (tests/lcm/pose_recorder.py,
# PyPI lcm) recording poses and camera_health_t. Without --move: counts the alarms of an unmoved
# rig (target 0). With --move k:n:mm:deg (MCTRACKD_TEST_SIM_MOVE_CAMERA): the latency from
# trigger n to camera k's first SUSPECT report on MCTRACK_CAMERA_HEALTH, and the alarms of the
# other cameras. Also: the largest CUSUM an unmoved camera reached (the margin to the threshold,
# 20), the baselines, and the median of the status line's solve p50 (--no-detector: with
# tracker.bump_detector.enabled false, for the cost). Prints one JSON line (also to --json);
# exit 1 when a target is missed.
# Usage: bump.sh [--build DIR] [--duration S] [--fps N] [--move k:n:mm:deg] [--no-detector]
#                [--json FILE] [--keep]
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${MCT_BUILD_DIR:-$SRC/build/ci}
DURATION=600
FPS=60
MOVE=
ENABLED=true
JSON=
KEEP=
while [ $# -gt 0 ]; do
  case $1 in
    --build) BUILD=${2:?}; shift 2 ;;
    --duration) DURATION=${2:?}; shift 2 ;;
    --fps) FPS=${2:?}; shift 2 ;;
    --move) MOVE=${2:?}; shift 2 ;;
    --no-detector) ENABLED=false; shift ;;
    --json) JSON=${2:?}; shift 2 ;;
    --keep) KEEP=1; shift ;;
    *) sed -n '2,13p' "$0" >&2; exit 2 ;;
  esac
done
D=$BUILD/daemon/mctrackd
GEN=$BUILD/lcmtypes/python
PY=$BUILD/lcmtypes/pyvenv/bin/python
[ -x "$D" ] && [ -x "$BUILD/tools/mctrack" ] && [ -x "$PY" ] ||
  { echo "bump.sh: needs mctrackd, mctrack and the lcm venv in $BUILD (run cli.daemon_bump once)" >&2; exit 2; }
WORK=$(mktemp -d /tmp/mctrack-bump.XXXXXX)
[ -n "$KEEP" ] || trap 'rm -rf "$WORK"' EXIT
K=60
"$BUILD/tools/mctrack" simulate --preset paper-r0.9 --seed 1 --frames $K --no-images --corners exact \
  --out "$WORK/s" >/dev/null
{
  echo "calibration: $WORK/s/gt/calibration.yaml"
  echo "log_level: debug"  # the 1 Hz status line (solve p50)
  echo "tracker: {bump_detector: {enabled: $ENABLED}}"
  echo "cameras:"
  for c in cam0 cam1 cam2 cam3 cam4; do
    echo "  - {id: $c, backend: sim, params: {preset: paper-r0.9, fps: $FPS, preload_frames: $K, seed: 1}}"
  done
} > "$WORK/mctrackd.yaml"
export PY D GEN WORK DURATION SRC MOVE
timeout $((DURATION + 300)) unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  "$PY" "$SRC/tests/lcm/pose_recorder.py" --types "$GEN" --csv "$WORK/poses.csv" \
    --health-csv "$WORK/health.csv" --timeout $((DURATION + 120)) --ready "$WORK/ready" >/dev/null &
  rec=$!
  for _ in $(seq 100); do [ -f "$WORK/ready" ] && break; sleep 0.1; done
  rc=0
  if [ -n "$MOVE" ]; then export MCTRACKD_TEST_SIM_MOVE_CAMERA=$MOVE; fi
  "$D" --config "$WORK/mctrackd.yaml" --run-for "$DURATION" 2>"$WORK/log" || rc=$?
  sleep 0.5; kill -INT $rec; wait $rec || true
  exit $rc
'
"$PY" - "$WORK" "$MOVE" "$JSON" <<'PY'
import csv, json, sys
work, move, out = sys.argv[1], sys.argv[2], sys.argv[3]
poses = list(csv.DictReader(open(work + "/poses.csv")))
try:
    health = list(csv.DictReader(open(work + "/health.csv")))
except FileNotFoundError:
    health = []
r = {"sets": len(poses), "tracking": sum(p["state"] == "TRACKING" for p in poses), "move": move}
moved = int(move.split(":")[0]) if move else -1
ids = sorted({h["camera_id"] for h in health})
r["alarms_unmoved"] = sum(max([int(h["alarms"]) for h in health if h["camera_id"] == c] + [0])
                          for c in ids if c != "cam%d" % moved)
r["max_cusum_unmoved"] = max([float(h["cusum"]) for h in health if h["camera_id"] != "cam%d" % moved] + [0])
r["baselines_px"] = {c: max([float(h["baseline_px"]) for h in health if h["camera_id"] == c] + [0]) for c in ids}
p50 = sorted(float(l.split("solve p50 ")[1].split()[0]) for l in open(work + "/log") if "solve p50 " in l)
r["solve_p50_us_median"] = p50[len(p50) // 2] if p50 else None
ok = r["alarms_unmoved"] == 0
if move:
    n = int(move.split(":")[1])
    t_move = min(int(p["utime"]) for p in poses if int(p["frame_set_seq"]) >= n)
    sus = [int(h["utime"]) for h in health if h["camera_id"] == "cam%d" % moved and h["state"] == "2"]
    r["latency_s"] = (min(sus) - t_move) * 1e-6 if sus else None
    ok = ok and sus and r["latency_s"] <= 2.0
r["ok"] = bool(ok)
print(json.dumps(r))
if out:
    open(out, "w").write(json.dumps(r) + "\n")
sys.exit(0 if ok else 1)
PY
grep -E "appears to have moved|no longer appears" "$WORK/log" | grep -v "status:" | head -5 || true
tail -3 "$WORK/log"
