# A session recorded through mctrackd states the response each camera's live corners are made
# with (its detections header's cameras[].response_gamma: the running calibration's, followed
# across a reload), so that `recalibrate` of it writes the same (docs/formats.md); and
# `recalibrate` beside the running service (its control socket answers) says it yields to it
# (docs/maintenance.md). LCM on memq:// and a unix socket: no packets sent.
source "$(dirname "$0")/lib.bash"
daemon_rig3  # D, $WORK/s (rig3), CAL: its ground truth
python3 - "$CAL" 1.5 <<'PY'
import sys, yaml
c = yaml.safe_load(open(sys.argv[1]))
c["cameras"][2]["response_gamma"] = float(sys.argv[2])
yaml.safe_dump(c, open(sys.argv[1], "w"))
PY
mkdir "$WORK/run" "$WORK/state"
{
  echo "calibration: $CAL"
  echo 'lcm: {url: "memq://"}'
  echo "control: {socket: $WORK/run/control.sock, group: root}"
  echo "cameras:"
  for c in cam0 cam1 cam2; do
    echo "  - {id: $c, backend: sim, params: {preset: rig3, fps: 10, preload_frames: 8, seed: 1}}"
  done
} >"$WORK/mctrackd.yaml"
STATE_DIRECTORY="$WORK/state" "$D" --config "$WORK/mctrackd.yaml" --run-for 120 2>"$WORK/log" &
PID=$!
trap 'kill $PID 2>/dev/null || true; [ -n "${KEEP_WORK:-}" ] || rm -rf "$WORK"' EXIT
for ((i = 0; i < 600; i++)); do [ -S "$WORK/run/control.sock" ] && break; sleep 0.05; done
[ -S "$WORK/run/control.sock" ] || fail "no control socket: $(tail -3 "$WORK/log")"
responses() {  # the detections header's responses, id=value (none: 1)
  head -n 1 "$1" | python3 -c 'import json, sys
print(" ".join("%s=%s" % (c["id"], c.get("response_gamma", 1)) for c in json.loads(sys.stdin.readline())["cameras"]))'
}
"$MCTRACK" record --config "$WORK/mctrackd.yaml" --out "$WORK/a" --duration 0.5 >/dev/null 2>"$WORK/a.err" ||
  fail "record: $(tail -3 "$WORK/a.err")"
[ "$(responses "$WORK/a/detections.jsonl")" = "cam0=1 cam1=1 cam2=1.5" ] || fail "header: $(responses "$WORK/a/detections.jsonl")"
# A reload with another response: the detector follows it, and so does the next recording.
python3 - "$CAL" 2.0 <<'PY'
import sys, yaml
c = yaml.safe_load(open(sys.argv[1]))
c["cameras"][2]["response_gamma"] = float(sys.argv[2])
yaml.safe_dump(c, open(sys.argv[1], "w"))
PY
kill -HUP $PID
for ((i = 0; i < 100; i++)); do grep -q "cam2: corner estimator response gamma 1.5 -> 2 " "$WORK/log" && break; sleep 0.05; done
grep -q "cam2: corner estimator response gamma 1.5 -> 2 " "$WORK/log" || fail "no reload: $(tail -3 "$WORK/log")"
"$MCTRACK" record --config "$WORK/mctrackd.yaml" --out "$WORK/b" --duration 0.5 >/dev/null 2>"$WORK/b.err" ||
  fail "record after the reload: $(tail -3 "$WORK/b.err")"
[ "$(responses "$WORK/b/detections.jsonl")" = "cam0=1 cam1=1 cam2=2.0" ] || fail "header after the reload: $(responses "$WORK/b/detections.jsonl")"
echo "ok: the recordings state cam2's response in use: 1.5, then 2 after the reload"
# recalibrate beside it (of the simulated session, which maps): the line, before the work.
rc=0
"$MCTRACK" recalibrate "$WORK/s/detections.jsonl" --config "$WORK/mctrackd.yaml" --no-held-out \
  --out "$WORK/r" >"$WORK/r.txt" 2>&1 || rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "recalibrate beside the service: exit $rc: $(tail -3 "$WORK/r.txt")"
head -n 1 "$WORK/r.txt" | grep -qx "mctrackd is running ($WORK/run/control.sock answers): recalibrating at nice 10 so that its threads come first (--geometry-threads N uses at most N cores)" ||
  fail "no yield line: $(head -2 "$WORK/r.txt")"
echo "ok: $(head -n 1 "$WORK/r.txt")"
kill -TERM $PID
wait $PID || fail "mctrackd exit $?: $(tail -3 "$WORK/log")"
echo PASS
