#!/usr/bin/env bash
# Soak benchmark of mctrackd (issue 12; a benchmark, not a CI test): the sim rig (paper-r0.9,
# 5 cameras 640x480, pre-rendered frames) at --fps for --duration s inside `unshare -n` over udpm
# on loopback, with a SIGHUP every --hup-every s and one camera (--camera) stopped and restarted
# every --restart-every s (MCTRACKD_TEST_SIM_STOP_CAMERA=k:n:p: silent from trigger n + j * p
# until the daemon re-arms it, ~2.3 s later). An independent subscriber (tests/lcm/pose_recorder.py,
# PyPI lcm) records every pose. Prints and writes to --csv: RSS, VmSize, threads and open fds every
# 10 s; then frame sets published vs expected, frame sets lost inside / outside the stopped
# camera's gaps, the reloads and the daemon's stop summary (bench/soak_report.py).
# Targets (exit 1 when missed): RSS growth after --warmup s < 1 MB (last sample - first sample
# after the warm-up), no frame set lost outside the gaps, the daemon stopped cleanly (exit 0; under
# LeakSanitizer: no leak reported). Exits 2 on setup errors. Bounded: the daemon stops itself
# (--run-for), everything runs under `timeout`, the work dir is removed unless --keep.
# Usage: soak.sh [--build DIR] [--mctrackd PATH] [--duration S] [--fps N] [--warmup S]
#                [--hup-every S] [--restart-every S] [--camera K] [--csv FILE] [--keep]
# --mctrackd runs another build of the daemon (e.g. -DMCT_SANITIZE=leak in its own build dir);
# --build must hold mctrack and the generated Python types (mct_lcmtypes_gen).
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${MCT_BUILD_DIR:-}
D=
DURATION=3600
FPS=60
WARMUP=60
HUP_EVERY=60
RESTART_EVERY=300
CAMERA=2
CSV=
usage() { sed -n '2,19p' "$0" >&2; exit 2; }
while [ $# -gt 0 ]; do
  case $1 in
    --build) BUILD=${2:?}; shift 2 ;;
    --mctrackd) D=${2:?}; shift 2 ;;
    --duration) DURATION=${2:?}; shift 2 ;;
    --fps) FPS=${2:?}; shift 2 ;;
    --warmup) WARMUP=${2:?}; shift 2 ;;
    --hup-every) HUP_EVERY=${2:?}; shift 2 ;;
    --restart-every) RESTART_EVERY=${2:?}; shift 2 ;;
    --camera) CAMERA=${2:?}; shift 2 ;;
    --csv) CSV=${2:?}; shift 2 ;;
    --keep) export KEEP_WORK=1; shift ;;
    -h|--help) usage ;;
    *) echo "soak.sh: unknown option $1" >&2; usage ;;
  esac
done
for v in "$DURATION" "$FPS" "$WARMUP" "$HUP_EVERY" "$RESTART_EVERY" "$CAMERA"; do
  [[ $v =~ ^[0-9]+$ ]] || { echo "soak.sh: not a whole number: $v" >&2; usage; }
done
[ "$DURATION" -gt "$WARMUP" ] || { echo "soak.sh: --duration must exceed --warmup" >&2; exit 2; }
[ "$CAMERA" -lt 5 ] || { echo "soak.sh: --camera must be 0..4" >&2; exit 2; }
[ -n "$BUILD" ] || { echo "soak.sh: give --build DIR or set MCT_BUILD_DIR" >&2; usage; }
BUILD=$(cd "$BUILD" && pwd)
export MCT_BUILD_DIR=$BUILD
D=${D:-$BUILD/daemon/mctrackd}
set -- "$BUILD/tools/mctrack" "$SRC"
source "$SRC/tests/cli/lib.bash"  # fail, lcm_venv, WORK (removed on exit unless --keep)
setup_fail() { echo "soak.sh: $*" >&2; exit 2; }
GEN=$BUILD/lcmtypes/python
[ -x "$MCTRACK" ] || setup_fail "mctrack not built: $MCTRACK"
[ -x "$D" ] || setup_fail "mctrackd not built: $D"
[ -f "$GEN/mctrack/__init__.py" ] || setup_fail "generated python types missing: $GEN"
command -v unshare >/dev/null || setup_fail "unshare not found"
CSV=${CSV:-$WORK/soak.csv}
lcm_venv
PRELOAD=60
"$MCTRACK" simulate --preset paper-r0.9 --seed 1 --frames $PRELOAD --no-images \
  --corners exact --out "$WORK/s" >/dev/null || setup_fail "mctrack simulate failed"
{
  echo "calibration: $WORK/s/gt/calibration.yaml"
  echo "cameras:"
  for c in cam0 cam1 cam2 cam3 cam4; do
    echo "  - {id: $c, backend: sim, params: {preset: paper-r0.9, fps: $FPS," \
      "preload_frames: $PRELOAD, seed: 1}}"
  done
} > "$WORK/mctrackd.yaml"
"$D" --check-config "$WORK/mctrackd.yaml" >/dev/null || setup_fail "bad config"
STOP_FRAMES=$((RESTART_EVERY * FPS))

echo "# mctrackd soak, $(date -u +%FT%TZ)"
echo "machine: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) CPUs; load: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "daemon: $D"
echo "5 cameras 640x480 sim paper-r0.9 at $FPS Hz for $DURATION s; SIGHUP every $HUP_EVERY s;" \
  "cam$CAMERA stopped every $RESTART_EVERY s (trigger $STOP_FRAMES + j x $STOP_FRAMES); warm-up $WARMUP s"
export PY SRC GEN WORK D CSV DURATION HUP_EVERY CAMERA STOP_FRAMES
rc=0
timeout $((DURATION + 300)) unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  "$PY" "$SRC/tests/lcm/pose_recorder.py" --types "$GEN" --csv "$WORK/poses.csv" \
    --timeout $((DURATION + 120)) --ready "$WORK/ready" >/dev/null &
  rec=$!; dpid=
  trap '"'"'kill $rec $dpid 2>/dev/null || true'"'"' EXIT
  for _ in $(seq 100); do [ -f "$WORK/ready" ] && break; sleep 0.1; done
  [ -f "$WORK/ready" ] || { echo "subscriber did not start" >&2; exit 2; }
  MCTRACKD_TEST_SIM_STOP_CAMERA=$CAMERA:$STOP_FRAMES:$STOP_FRAMES \
    "$D" --config "$WORK/mctrackd.yaml" --run-for "$DURATION" 2>"$WORK/log" &
  dpid=$!
  start=$(date +%s)
  echo "elapsed_s,rss_kb,vmsize_kb,threads,fds,poses" > "$CSV"
  next_sample=0; next_hup=$HUP_EVERY
  while kill -0 $dpid 2>/dev/null; do
    now=$(( $(date +%s) - start ))
    if [ $now -ge $next_sample ]; then
      st=/proc/$dpid/status
      rss=$(awk "/^VmRSS/{print \$2}" $st 2>/dev/null || true)
      vm=$(awk "/^VmSize/{print \$2}" $st 2>/dev/null || true)
      th=$(awk "/^Threads/{print \$2}" $st 2>/dev/null || true)
      fds=$(ls /proc/$dpid/fd 2>/dev/null | wc -l || true)
      poses=$(( $(wc -l < "$WORK/poses.csv") - 1 ))
      [ -z "$rss" ] || { echo "$now,$rss,$vm,$th,$fds,$poses" >> "$CSV"; echo "t=${now}s rss ${rss} kB, threads $th, fds $fds, poses $poses"; }
      next_sample=$((next_sample + 10))
    fi
    if [ $now -ge $next_hup ] && [ $now -lt $((DURATION - 5)) ]; then
      kill -HUP $dpid 2>/dev/null || true
      next_hup=$((next_hup + HUP_EVERY))
    fi
    sleep 1
  done
  drc=0; wait $dpid || drc=$?; dpid=
  sleep 0.5; kill -INT $rec; wait $rec || true; rec=
  echo "mctrackd exit status $drc"
  exit $drc
' || rc=$?
[ $rc -ne 2 ] || exit 2
[ $rc -ne 124 ] || echo "soak.sh: the run did not stop by itself; killed by timeout" >&2
python3 "$SRC/bench/soak_report.py" --csv "$CSV" --poses "$WORK/poses.csv" --log "$WORK/log" \
  --fps "$FPS" --warmup "$WARMUP" --stop-frames "$STOP_FRAMES" --hup-every "$HUP_EVERY" \
  --daemon-rc "$rc" --json "$WORK/report.json"
