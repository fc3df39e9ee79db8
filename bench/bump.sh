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
# exit 1 when a target is missed. --heal (with --move): tracker.auto_heal on; also the time from
# the move to the camera's heal (reported OK again), the healed pose vs its new true pose, and
# the poses from 0.5 s after the heal vs the ground truth (tests/lcm/compare_trajectory.py).
# Usage: bump.sh [--build DIR] [--duration S] [--fps N] [--move k:n:mm:deg] [--no-detector]
#                [--heal] [--frames K] [--json FILE] [--keep]
# --frames: distinct scene frames the sim preloads and cycles (default 60: 1 s of motion at 60 Hz).
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${MCT_BUILD_DIR:-$SRC/build/ci}
DURATION=600
FPS=60
MOVE=
ENABLED=true
HEAL=false
JSON=
KEEP=
K=60
while [ $# -gt 0 ]; do
  case $1 in
    --build) BUILD=${2:?}; shift 2 ;;
    --duration) DURATION=${2:?}; shift 2 ;;
    --fps) FPS=${2:?}; shift 2 ;;
    --move) MOVE=${2:?}; shift 2 ;;
    --no-detector) ENABLED=false; shift ;;
    --heal) HEAL=true; shift ;;
    --json) JSON=${2:?}; shift 2 ;;
    --keep) KEEP=1; shift ;;
    --frames) K=${2:?}; shift 2 ;;
    *) sed -n '2,17p' "$0" >&2; exit 2 ;;
  esac
done
D=$BUILD/daemon/mctrackd
GEN=$BUILD/lcmtypes/python
PY=$BUILD/lcmtypes/pyvenv/bin/python
[ -x "$D" ] && [ -x "$BUILD/tools/mctrack" ] && [ -x "$PY" ] ||
  { echo "bump.sh: needs mctrackd, mctrack and the lcm venv in $BUILD (run cli.daemon_bump once)" >&2; exit 2; }
WORK=$(mktemp -d /tmp/mctrack-bump.XXXXXX)
[ -n "$KEEP" ] || trap 'rm -rf "$WORK"' EXIT
"$BUILD/tools/mctrack" simulate --preset paper-r0.9 --seed 1 --frames $K --no-images --corners exact \
  --out "$WORK/s" >/dev/null
{
  cp "$WORK/s/gt/calibration.yaml" "$WORK/calibration.yaml"
  echo "calibration: $WORK/calibration.yaml"
  echo "log_level: debug"  # the 1 Hz status line (solve p50)
  echo "tracker: {auto_heal: $HEAL, bump_detector: {enabled: $ENABLED}}"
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
if [ "$HEAL" = true ]; then
  IFS=: read -r k _ mm deg <<<"$MOVE"
  python3 "$SRC/tests/cli/move_camera.py" "$WORK/s/gt/calibration.yaml" "$WORK/moved_truth.yaml" "$k" "$mm" "$deg"
fi
"$PY" - "$WORK" "$MOVE" "$JSON" "$HEAL" "$K" "$SRC" <<'PY'
import csv, json, math, re, subprocess, sys
work, move, out, heal = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4] == "true"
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
if move and heal:
    cam = "cam%d" % moved
    back = [int(h["utime"]) for h in health if h["camera_id"] == cam and h["state"] == "1"
            and sus and int(h["utime"]) > min(sus)]
    r["heal_s"] = (min(back) - t_move) * 1e-6 if back else None
    line = [l for l in open(work + "/log") if "auto-heal: " in l]
    r["heal_log"] = line[-1].split("auto-heal: ")[1].strip()[:200] if line else None
    def pose(path):
        cams = open(path).read().split("- id: ")
        for c in cams:
            if c.startswith(cam + "\n") or c.startswith(cam + " "):
                m = re.search(r"rig_from_camera: \{q: \[([^\]]*)\], t: \[([^\]]*)\]\}", c)
                return [float(v) for v in m.group(1).split(",")], [float(v) for v in m.group(2).split(",")]
    try:
        (qa, ta), (qb, tb) = pose(work + "/calibration.healed.yaml"), pose(work + "/moved_truth.yaml")
        r["healed_vs_truth_mm"] = round(1e3 * math.dist(ta, tb), 4)
        dot = abs(sum(a * b for a, b in zip(qa, qb)))
        r["healed_vs_truth_deg"] = round(math.degrees(2 * math.acos(min(1.0, dot))), 5)
    except (OSError, TypeError, AttributeError):
        r["healed_vs_truth_mm"] = None
    def accuracy(rows, name):  # median / p95 position (mm) and rotation (deg) error
        with open("%s/%s.csv" % (work, name), "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(poses[0].keys()))
            w.writeheader()
            w.writerows(rows)
        subprocess.run([sys.executable, sys.argv[6] + "/tests/lcm/compare_trajectory.py",
                        "%s/%s.csv" % (work, name), work + "/s/gt/trajectory.csv",
                        "--period-frames", sys.argv[5], "--json", "%s/cmp_%s.json" % (work, name)],
                       check=False, stdout=subprocess.DEVNULL)
        try:
            j = json.load(open("%s/cmp_%s.json" % (work, name)))
        except (OSError, ValueError):
            return None
        return {"poses": j["compared"], "mm": [round(j["position_mm"][q], 4) for q in ("median", "p95")],
                "deg": [round(j["rotation_deg"][q], 4) for q in ("median", "p95")]}
    r["before_move"] = accuracy([p for p in poses if int(p["frame_set_seq"]) < n], "before")
    if back:
        r["after_heal"] = accuracy([p for p in poses if int(p["utime"]) > min(back) + 500000], "healed")
    ok = ok and r["heal_s"] is not None
r["ok"] = bool(ok)
print(json.dumps(r))
if out:
    open(out, "w").write(json.dumps(r) + "\n")
sys.exit(0 if ok else 1)
PY
grep -E "appears to have moved|no longer appears" "$WORK/log" | grep -v "status:" | head -5 || true
tail -3 "$WORK/log"
