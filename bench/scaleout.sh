#!/usr/bin/env bash
# Scale-out benchmark (issue 13, docs/scale-out.md), one host, inside `unshare -n` over udpm on
# loopback (ttl=0): the same sim rig run (a) as one role-all mctrackd and (b) as a role-detect
# node with every camera plus a role-fuse node without cameras. Per run: CPU of the tracking
# process (role all / the fusion node) over a steady window after its 'ready' line, latency
# percentiles of the poses (tests/lcm/latency_stats.py stats: publish - exposure; publish -
# arrival; publish - detection_done, which for received cameras is the last detection's
# reception at the fusion node), and for (b) the node_detections_t bytes per camera per second
# on the wire (LCM payload, from an independent Python subscriber). Same host: every process
# reads the same CLOCK_MONOTONIC, so the latencies span both nodes.
# Not comparable one to one: a detection node gets no predictions from the fusion node yet
# (issue 13 item 2), so it searches every frame in full where role all searches regions.
# --loss P: the fusion node drops P % of the received messages (MCTRACKD_TEST_RECEIVE_LOSS_PCT):
# poses must continue, the loss shows per node as `lost` (with the node's own drops).
# Usage: scaleout.sh [--build DIR] [--preset P] [--fps F] [--duration S] [--loss P]
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${MCT_BUILD_DIR:-$SRC/build/ci}
PRESET=paper-r0.9
FPS=30
DURATION=10
LOSS=0
while [ $# -gt 0 ]; do
  case $1 in
    --build) BUILD=$2; shift 2 ;;
    --preset) PRESET=$2; shift 2 ;;
    --fps) FPS=$2; shift 2 ;;
    --duration) DURATION=$2; shift 2 ;;
    --loss) LOSS=$2; shift 2 ;;
    *) echo "usage: $0 [--build DIR] [--preset P] [--fps F] [--duration S]" >&2; exit 2 ;;
  esac
done
D=$BUILD/daemon/mctrackd
GEN=$BUILD/lcmtypes/python
PY=$BUILD/lcmtypes/pyvenv/bin/python
STATS=$SRC/tests/lcm/latency_stats.py
[ -x "$PY" ] || { echo "no PyPI lcm venv at $PY: run tests/cli/lcm_python.sh once" >&2; exit 2; }
WORK=$(mktemp -d /tmp/mct-scaleout.XXXXXX)
K=60
"$BUILD/tools/mctrack" simulate --preset "$PRESET" --seed 1 --frames $K --no-images \
  --corners exact --out "$WORK/s" >/dev/null 2>&1
CAMS=$(python3 -c "import yaml,sys; print(' '.join(c['id'] for c in yaml.safe_load(open(sys.argv[1]))['cameras']))" "$WORK/s/gt/calibration.yaml" 2>/dev/null ||
  grep -oE '^  - id: [A-Za-z0-9_-]+' "$WORK/s/gt/calibration.yaml" | awk '{print $3}' | paste -sd' ')
cams_yaml() {
  for c in $CAMS; do
    echo "  - {id: $c, backend: sim, params: {preset: $PRESET, fps: $FPS, preload_frames: $K, seed: 1}}"
  done
}
{ echo "calibration: $WORK/s/gt/calibration.yaml"; echo "cameras:"; cams_yaml; } > "$WORK/all.yaml"
{ echo "calibration: $WORK/s/gt/calibration.yaml"; echo "role: detect"; echo "node: {id: det-a}"
  echo "cameras:"; cams_yaml; } > "$WORK/detect.yaml"
{ echo "calibration: $WORK/s/gt/calibration.yaml"; echo "role: fuse"; echo "node: {id: fusion}"
  echo "cameras: []"; echo "fuse: {cameras: [$(echo $CAMS | sed 's/ /, /g')], fps: $FPS}"; } > "$WORK/fuse.yaml"
export D GEN PY STATS WORK FPS DURATION SRC LOSS
run() {  # run MODE: all | split
  local mode=$1 dir=$WORK/$1
  mkdir -p "$dir"
  MODE=$mode DIR=$dir unshare -n bash -c '
    set -euo pipefail
    source "$SRC/tests/cli/scaleout.bash"
    netns_lo
    start_pose_recorder "$DIR/poses.csv" "$DIR/ready" $((DURATION + 60))
    if [ "$MODE" = split ]; then
      "$PY" - "$GEN" "$DIR/wire.json" $((DURATION + 4)) <<PY &
import json, sys, time
sys.path.insert(0, sys.argv[1])
import lcm
n, b, per = 0, 0, {}
def on(ch, data):
    global n, b
    n += 1; b += len(data); per[ch] = per.get(ch, 0) + len(data)
lc = lcm.LCM("udpm://239.255.76.67:7667?ttl=0")
lc.subscribe("MCTRACK_NODE_DETECTIONS_.*", on)
t0 = time.monotonic(); end = t0 + float(sys.argv[3])
while time.monotonic() < end: lc.handle_timeout(100)
dt = time.monotonic() - t0
json.dump({"seconds": dt, "messages": n, "bytes": b, "bytes_per_s_per_camera":
           {k: v / dt for k, v in per.items()}}, open(sys.argv[2], "w"), indent=1)
PY
      wire=$!
    fi
    if [ "$MODE" = all ]; then
      "$D" --config "$WORK/all.yaml" --run-for $((DURATION + 6)) 2>"$DIR/log" &
      pid=$!
    else
      MCTRACKD_TEST_RECEIVE_LOSS_PCT=$LOSS "$D" --config "$WORK/fuse.yaml" \
        --run-for $((DURATION + 6)) 2>"$DIR/log" &
      pid=$!
      "$D" --config "$WORK/detect.yaml" --run-for $((DURATION + 6)) 2>"$DIR/detect.log" &
    fi
    python3 "$STATS" cpu --pid $pid --log "$DIR/log" --json "$DIR/cpu.json" --settle 2 \
      --window $DURATION || true
    wait
  ' || true
  python3 "$STATS" stats --csv "$dir/poses.csv" --fps "$FPS" --cpu "$dir/cpu.json" \
    --log "$dir/log" --json "$dir/stats.json" || true
}
run all
run split
python3 - "$WORK" <<'PY'
import csv, json, math, os, sys
w = sys.argv[1]
def pct(v, q):
    v = sorted(v)
    return v[max(0, math.ceil(q * len(v)) - 1)] if v else float("nan")
for mode in ("all", "split"):
    d = os.path.join(w, mode)
    j = json.load(open(os.path.join(d, "stats.json")))
    cpu = json.load(open(os.path.join(d, "cpu.json")))
    rows = [r for r in csv.DictReader(open(os.path.join(d, "poses.csv")))
            if cpu["t0_ns"] <= int(r["publish_mono_ns"]) <= cpu["t1_ns"]]
    def lat(a, b):
        return [(int(r[b]) - int(r[a])) * 1e-6 for r in rows]
    e, ar, dd = (lat("exposure_mono_ns", "publish_mono_ns"), lat("arrival_mono_ns", "publish_mono_ns"),
                 lat("detection_done_mono_ns", "publish_mono_ns"))
    daemon = j.get("daemon", {})
    print("%-5s load %s  CPU %.1f %% of 2 cores  %d poses (%d tracking) in %.0f s; "
          "exposure->publish p50 %.2f p99 %.2f ms; arrival->publish p50 %.2f p99 %.2f ms; "
          "last detection->publish p50 %.2f p99 %.2f ms" % (
              mode, cpu["loadavg_start"][0], cpu["cpu_pct_of_2_cores"], len(rows),
              sum(r["state"] == "TRACKING" for r in rows), cpu["window_s"], pct(e, .5), pct(e, .99),
              pct(ar, .5), pct(ar, .99), pct(dd, .5), pct(dd, .99)))
    logs = [os.path.join(d, "log")] + ([os.path.join(d, "detect.log")] if mode == "split" else [])
    for line in (l for f in logs for l in open(f)):
        if "stopped after" in line or "detections received" in line or "dropped (" in line:
            print("      " + line.split("info: ", 1)[-1].strip()[:160])
wire = os.path.join(w, "split", "wire.json")
if os.path.isfile(wire):
    j = json.load(open(wire))
    per = j["bytes_per_s_per_camera"]
    print("wire: %d node_detections_t in %.1f s, %.0f bytes/message, per camera %s B/s" % (
        j["messages"], j["seconds"], j["bytes"] / max(1, j["messages"]),
        ", ".join("%.0f" % v for v in per.values())))
print("work dir:", w)
PY
