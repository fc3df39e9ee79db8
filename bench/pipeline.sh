#!/usr/bin/env bash
# Pipeline benchmark of mctrackd (issue 3): 5 sim cameras x 640x480 (preset paper-r0.9,
# pre-rendered frames) at each frame rate, inside `unshare -n` over udpm on loopback. Per run:
# CPU of the daemon process (utime+stime from /proc, a steady window after the 'ready:' line:
# preload excluded), frame -> LCM publish latency from an independent subscriber
# (tests/lcm/pose_recorder.py, PyPI lcm), frame sets lost (seq gaps + trigger ticks missing
# from the exposure grid), drops (MCTRACK_STATUS over the window) and the daemon's stop summary.
# Latency (same host clock): publish_mono_ns - exposure_mono_ns, and frame arrival -> publish =
# publish_mono_ns - arrival_mono_ns (arrival = the earliest host arrival among the set's frames,
# stamped in the capture callback). For the sim, exposure = the trigger grid instant and
# arrival = right after the image copy into the pool buffer, so publish - exposure exceeds
# arrival -> publish by the trigger-thread wake-up and the image copy.
# A benchmark: exits non-zero only on setup errors, except --check (60 Hz targets: CPU < 35 % of
# 2 cores, p99 <= 4 ms, nothing lost; best of --repeat runs; exit 1 when no run meets them).
# Usage: pipeline.sh [--build DIR] [--fps "60 90 ..."] [--duration S] [--settle S]
#                    [--repeat N] [--preload N] [--roi "true false"] [--check] [--keep]
#                    [--nice N] [--rt PRIO] [--env VAR=VALUE]... [--full-every N]
#                    [--full-search background|inline] [--cam-rt PRIO] [--threads N]
# --nice runs the daemon under `nice -n N` (root: N < 0 shields it from a shared machine's
# compile load); --rt runs every daemon thread SCHED_FIFO PRIO (chrt -f; near a dedicated
# machine; the unit allows <= 20 for detection threads); --full-every sets the detector's
# full_frame_every_n (default: the daemon's); --full-search sets where those full frames run
# (detector.full_frame_search, default: the daemon's); --cam-rt gives every camera
# `rt_priority: PRIO` in the config (the daemon's own per-thread SCHED_FIFO for the detection
# threads, as a deployment sets it; the tracker and the sim's capture threads stay normal); --env passes a variable to the daemon, e.g.
# OPENCV_FOR_THREADS_NUM=1. --threads sets the config's `threads` (cameras detecting at once).
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${MCT_BUILD_DIR:-}
FPS_LIST="60 90 120 180 240 300"
DURATION=10
SETTLE=2
REPEAT=3
PRELOAD=60
ROI_LIST="true false"
CHECK=0
NICE=0
FULL_EVERY=
FULL_SEARCH=
CAM_RT=
THREADS=
RT=0
DENV=
usage() { sed -n '2,26p' "$0" >&2; exit 2; }
while [ $# -gt 0 ]; do
  case $1 in
    --build) BUILD=${2:?}; shift 2 ;;
    --fps) FPS_LIST=${2:?}; shift 2 ;;
    --duration) DURATION=${2:?}; shift 2 ;;
    --settle) SETTLE=${2:?}; shift 2 ;;
    --repeat) REPEAT=${2:?}; shift 2 ;;
    --preload) PRELOAD=${2:?}; shift 2 ;;
    --roi) ROI_LIST=${2:?}; shift 2 ;;
    --check) CHECK=1; shift ;;
    --nice) NICE=${2:?}; shift 2 ;;
    --rt) RT=${2:?}; shift 2 ;;
    --full-every) FULL_EVERY=${2:?}; shift 2 ;;
    --full-search) FULL_SEARCH=${2:?}; shift 2 ;;
    --cam-rt) CAM_RT=${2:?}; shift 2 ;;
    --threads) THREADS=${2:?}; shift 2 ;;
    --env) DENV="$DENV ${2:?}"; shift 2 ;;
    --keep) export KEEP_WORK=1; shift ;;
    -h|--help) usage ;;
    *) echo "pipeline.sh: unknown option $1" >&2; usage ;;
  esac
done
[ -n "$BUILD" ] || { echo "pipeline.sh: give --build DIR or set MCT_BUILD_DIR" >&2; usage; }
export MCT_BUILD_DIR=$BUILD
MCTRACK=$BUILD/tools/mctrack
set -- "$MCTRACK" "$SRC"
source "$SRC/tests/cli/lib.bash"  # fail, lcm_venv, WORK (removed on exit unless --keep)
D=$BUILD/daemon/mctrackd
GEN=$BUILD/lcmtypes/python
STATS=$SRC/tests/lcm/latency_stats.py
[ -x "$MCTRACK" ] || fail "mctrack not built: $MCTRACK"
[ -x "$D" ] || fail "mctrackd not built: $D"
[ -f "$GEN/mctrack/__init__.py" ] || fail "generated python types missing (mct_lcmtypes_gen): $GEN"
command -v unshare >/dev/null || fail "unshare not found"
lcm_venv
"$MCTRACK" simulate --preset paper-r0.9 --seed 1 --frames "$PRELOAD" --no-images \
  --corners exact --out "$WORK/s" >/dev/null || fail "mctrack simulate failed"

# run_one ROI FPS TAG: one daemon run; leaves $WORK/TAG/stats.json.
run_one() {
  local roi=$1 fps=$2 dir=$WORK/$3
  mkdir -p "$dir"
  {
    echo "calibration: $WORK/s/gt/calibration.yaml"
    [ -z "$THREADS" ] || echo "threads: $THREADS"
    echo "detector: {roi_search: $roi${FULL_EVERY:+, full_frame_every_n: $FULL_EVERY}${FULL_SEARCH:+, full_frame_search: $FULL_SEARCH}}"
    echo "cameras:"
    for c in cam0 cam1 cam2 cam3 cam4; do
      echo "  - {id: $c, backend: sim, params: {preset: paper-r0.9, fps: $fps," \
        "preload_frames: $PRELOAD, seed: 1}${CAM_RT:+, rt_priority: $CAM_RT}}"
    done
  } > "$dir/mctrackd.yaml"
  "$D" --check-config "$dir/mctrackd.yaml" >/dev/null || fail "bad config $dir/mctrackd.yaml"
  uptime > "$dir/uptime"
  export PY D GEN STATS dir SETTLE DURATION NICE RT DENV
  timeout $((SETTLE + DURATION + 300)) unshare -n bash -c '
    set -euo pipefail
    ip link set lo up multicast on
    ip route add 224.0.0.0/4 dev lo
    "$PY" "$STATS" status --types "$GEN" --jsonl "$dir/status.jsonl" --ready "$dir/ready.s" &
    st=$!
    rec=; dpid=
    trap '"'"'kill $st $rec $dpid 2>/dev/null || true'"'"' EXIT
    "$PY" "$(dirname "$STATS")/pose_recorder.py" --types "$GEN" --csv "$dir/poses.csv" \
      --timeout 600 --ready "$dir/ready.p" >/dev/null &
    rec=$!
    for _ in $(seq 100); do [ -f "$dir/ready.p" ] && [ -f "$dir/ready.s" ] && break; sleep 0.1; done
    [ -f "$dir/ready.p" ] && [ -f "$dir/ready.s" ] || { echo "subscribers did not start" >&2; exit 1; }
    sched=(nice -n "$NICE"); [ "$RT" -gt 0 ] && sched=(chrt -f "$RT")
    env $DENV "${sched[@]}" "$D" --config "$dir/mctrackd.yaml" --run-for $((SETTLE + DURATION + 3)) 2>"$dir/log" &
    dpid=$!
    crc=0; python3 "$STATS" cpu --pid $dpid --log "$dir/log" --json "$dir/cpu.json" \
      --settle "$SETTLE" --window "$DURATION" || crc=$?
    drc=0; wait $dpid || drc=$?
    sleep 0.3; kill -INT $rec $st; wait $rec || true; wait $st || true; rec=; st=; dpid=
    [ $drc -eq 0 ] || { echo "mctrackd exited $drc" >&2; exit 1; }
    exit $crc
  ' || fail "run roi=$roi fps=$fps failed: $(tail -3 "$dir/log" 2>/dev/null)"
  python3 "$STATS" stats --csv "$dir/poses.csv" --fps "$fps" --cpu "$dir/cpu.json" \
    --status "$dir/status.jsonl" --log "$dir/log" --json "$dir/stats.json" \
    || fail "no usable poses in run roi=$roi fps=$fps"
}

echo "# mctrackd pipeline benchmark, $(date -u +%FT%TZ)"
echo "machine: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) CPUs; kernel $(uname -r)"
echo "build: $BUILD ($(sed -n 's/^CMAKE_BUILD_TYPE:STRING=//p' "$BUILD/CMakeCache.txt" 2>/dev/null))"
echo "daemon: nice $NICE, SCHED_FIFO ${RT} (0: off), env:${DENV:- none}, full_frame_every_n ${FULL_EVERY:-default}, full_frame_search ${FULL_SEARCH:-default}, camera rt_priority ${CAM_RT:-none}"
echo "5 cameras 640x480 sim paper-r0.9, preload $PRELOAD, window ${DURATION} s after ready + ${SETTLE} s"
echo "latency = publish_mono_ns - exposure_mono_ns (sim: exposure = trigger)"
echo "arrival→publish = publish_mono_ns - arrival_mono_ns (earliest frame arrival of the set; sim: after the image copy into the pool buffer)"

if [ $CHECK -eq 1 ]; then
  for i in $(seq "$REPEAT"); do
    run_one true 60 "check$i"
    echo "load: $(cat "$WORK/check$i/uptime")"
    if python3 "$STATS" check --json "$WORK/check$i/stats.json"; then echo PASS; exit 0; fi
  done
  fail "60 Hz targets not met in $REPEAT runs"
fi

echo
echo "$(python3 -c "import sys; sys.path.insert(0, sys.argv[1]); import latency_stats as l; print(l.ROW_HEADER)" "$(dirname "$STATS")")"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
for roi in $ROI_LIST; do
  for fps in $FPS_LIST; do
    runs=1
    [ "$fps" = 60 ] && runs=$REPEAT
    for i in $(seq "$runs"); do
      run_one "$roi" "$fps" "r-$roi-$fps-$i"
      python3 "$STATS" row --json "$WORK/r-$roi-$fps-$i/stats.json" --roi "$roi" --run "$i"
    done
  done
done
echo
echo "Columns: CPU = utime+stime of mctrackd over the window / (window x 2 cores); latency over the"
echo "poses published in the window (p50/p99/max: publish - exposure; arrival→publish p50/p99:"
echo "publish - earliest frame arrival of the set); det p99 = max over cameras and 1 s status"
echo "periods of the daemon's detection p99; sets lost = frame_set_seq gaps (+ trigger ticks"
echo "missing from the exposure grid, which do not advance seq); drops = camera drops in the window (status);"
echo "incomplete = daemon stop summary, whole run. sustained = nothing lost/dropped and p99 <= 4 ms."
echo "Per-phase latency (ms, p50/p99) and per-thread CPU (s in window; tid order: main, tracker,"
echo "detection x5, capture x5, trigger, if 13 threads):"
for f in "$WORK"/r-*/stats.json; do
  python3 - "$f" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
l = j["latency_ms"]
ph = " ".join("%s %.2f/%.2f" % (k.replace("_minus_", "-"), v["p50"], v["p99"]) for k, v in l.items())
th = " ".join("%.2f" % t["cpu_s"] for t in j["cpu"]["threads"])
print("  %s: %s | threads: %s" % (sys.argv[1].split("/")[-2], ph, th))
PY
done
[ -n "${KEEP_WORK:-}" ] && echo "work dir kept: $WORK"
exit 0
