# mctrack listen, pose_recorder.py and compare_trajectory.py. URL / config errors and the
# trajectory comparison run here; everything that sends packets re-runs this script inside
# `unshare -n` (a fresh network namespace with only its loopback), against lcm_publish_sample
# in "sequence" mode: round i publishes wand_2 (TRACKING) with frame_set_seq 4294967301 + i and
# utime 1767225600123456 + 33333 i, plus "box" (LOST, same fields) on even rounds, and a status.
source "$(dirname "$0")/lib.bash"
BUILD=${MCT_BUILD_DIR:-$(cd "$(dirname "$MCTRACK")/.." && pwd)}
PUB=$BUILD/lcmtypes/lcm_publish_sample
GEN=$BUILD/lcmtypes/python
VENV=$BUILD/lcmtypes/pyvenv
PY=$VENV/bin/python
REC=$SRC/tests/lcm/pose_recorder.py
CMP=$SRC/tests/lcm/compare_trajectory.py
URL='udpm://239.255.76.67:7667?ttl=0'

# check_csv FILE N: header, N rows, every value exactly as the sequence publisher sent it.
check_csv() {
  python3 - "$1" "$2" <<'PY'
import sys
path, n = sys.argv[1], int(sys.argv[2])
lines = open(path).read().splitlines()
head = ("frame_set_seq,object,state,utime,x_m,y_m,z_m,qw,qx,qy,qz,rms_px,num_cameras,"
        "num_markers,exposure_mono_ns,arrival_mono_ns,detection_done_mono_ns,solve_done_mono_ns,"
        "publish_mono_ns")
assert lines[0] == head, "header: " + lines[0]
rows = lines[1:]
assert len(rows) == n, "%d rows, want %d" % (len(rows), n)
tail = ("0.10000000000000001,-2.5,2.0000000000000004,0.92387953251128674,0,"
        "-0.38268343236508978,1.0000000000000001e-17,0.100000001,3,4,1000000000123,"
        "1000000876543,1000002500123,1000003100123,1000003200123")
last = {}
for r in rows:
    seq, obj = int(r.split(",")[0]), r.split(",")[1]
    i = seq - 4294967301
    assert 0 <= i < 100000, r
    state = {"wand_2": "TRACKING", "box": "LOST"}[obj]
    want = "%d,%s,%s,%d,%s" % (seq, obj, state, 1767225600123456 + 33333 * i, tail)
    assert r == want, "row\n %s\nwant\n %s" % (r, want)
    assert obj == "wand_2" or i % 2 == 0, "box on an odd round: " + r
    if obj in last:  # consecutive rounds, nothing lost or repeated on the loopback
        assert seq - last[obj] == (1 if obj == "wand_2" else 2), "seq jump: " + r
    last[obj] = seq
counts = {o: sum(1 for r in rows if r.split(",")[1] == o) for o in ("wand_2", "box")}
print("ok: %s: %d rows exact %s" % (path, n, counts))
PY
}

# Inside the namespace: publisher and receivers.
in_netns() {
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  local pub

  # --count without any publisher: exit 1 after --duration, clear message.
  local t0=$SECONDS
  expect_fail "no pose received on MCTRACK_POSE_.* (url $URL) within" \
    "$MCTRACK" listen --count 3 --duration 0.5
  [ $((SECONDS - t0)) -le 3 ] || fail "--duration 0.5 took $((SECONDS - t0)) s"
  # --duration alone with nothing received: a clean stop with an empty summary.
  "$MCTRACK" listen --duration 0.3 >"$WORK/empty.txt" || fail "listen --duration exited non-zero"
  grep -q '^summary: 0 poses, 0 status messages' "$WORK/empty.txt" || fail "$(cat "$WORK/empty.txt")"

  # --count 12 --csv, printed lines (stdout is a file: one block per --interval).
  "$PUB" "$URL" 3000 10 sequence & pub=$!
  timeout 20 "$MCTRACK" listen --count 12 --csv "$WORK/listen.csv" --interval 0.05 \
    >"$WORK/listen.txt" || fail "listen --count 12 failed"
  check_csv "$WORK/listen.csv" 12
  local out=$WORK/listen.txt re
  re='^wand_2 +TRACKING +pos +100\.0 +-2500\.0 +2000\.0 mm  rot +-?0\.00 +-45\.00 +-?0\.00 deg  '
  re+='rms 0\.10 px  cams 3 markers 4  [0-9.]+ Hz  latency 3\.200 ms  seq 42949673[0-9]+$'
  grep -qE "$re" "$out" || fail "no wand_2 line like /$re/ in: $(cat "$out")"
  [ "$(grep -c '^wand_2' "$out")" = "$(grep -cE "$re" "$out")" ] || fail "odd wand_2 line: $(cat "$out")"
  grep -qE '^box +LOST +pos +100\.0 +-2500\.0 +2000\.0 mm .* seq [0-9]+$' "$out" || fail "no box line"
  grep -qF 'status: calibration rig3-α-2026, objects 1/2 tracked, solve p50 812.5 us p99 2100.3 us | cam0 OK 30.0 fps drops 3 late 1 | cam1 ERROR 0.0 fps drops 0 late 2' "$out" \
    || fail "no status line in: $(cat "$out")"
  grep -qE '^summary: 12 poses, [0-9]+ status messages' "$out" || fail "summary: $(cat "$out")"
  grep -qE '^  wand_2: 8 messages, [0-9.]+ Hz, TRACKING 8, LOST 0, SEARCHING 0, seq gaps 0$' "$out" \
    || fail "wand_2 summary: $(cat "$out")"
  grep -qE '^  box: 4 messages, [0-9.]+ Hz, TRACKING 0, LOST 4, SEARCHING 0, seq gaps 3$' "$out" \
    || fail "box summary: $(cat "$out")"
  echo "ok: listen --count 12: lines and summary"

  # --json, --objects: only wand_2, one JSON object per line.
  timeout 20 "$MCTRACK" listen --json --count 5 --objects wand_2 >"$WORK/listen.jsonl" \
    || fail "listen --json failed"
  python3 - "$WORK/listen.jsonl" <<'PY' || fail "json lines"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
poses = [j for j in lines if j["type"] == "pose"]
assert len(poses) == 5 and all(p["object"] == "wand_2" for p in poses), poses
p = poses[-1]
assert p["state"] == "TRACKING" and p["camera_ids"] == ["cam0", "cam1", "cam-2"], p
assert p["marker_ids"] == [0, 7, 49, 2**31 - 1] and abs(p["latency_ms"] - 3.2) < 1e-9, p
assert max(abs(a - b) for a, b in zip(p["rotvec_deg"], [0, -45, 0])) < 1e-9, p
assert p["position_m"] == [0.1, -2.5, 2.0000000000000004], p
s = lines[-1]
assert s["type"] == "summary" and s["poses"] == 5 and list(s["objects"]) == ["wand_2"], s
st = [j for j in lines if j["type"] == "status"]
assert all(x["cameras"][1]["state"] == "ERROR" for x in st), st
print("ok: --json: %d poses, %d status lines, summary" % (len(poses), len(st)))
PY

  # --config: url and channels from the lcm section, objects from the objects list; the
  # calibration it names does not exist here. --url wins over the config.
  cat >"$WORK/mctrackd.yaml" <<EOF
calibration: /nonexistent/calibration.yaml
lcm:
  url: "$URL"
  pose_channel_prefix: MCTRACK_POSE_
  status_channel: MCTRACK_STATUS
  publish_detections: true
objects: [box]
EOF
  timeout 20 "$MCTRACK" listen --config "$WORK/mctrackd.yaml" --count 3 --csv "$WORK/box.csv" \
    >"$WORK/box.txt" || fail "listen --config failed: $(cat "$WORK/box.txt")"
  [ "$(cut -d, -f2 "$WORK/box.csv" | sort -u | tr '\n' ' ')" = "box object " ] \
    || fail "--config objects [box] not applied: $(cat "$WORK/box.csv")"
  expect_fail "no pose received" "$MCTRACK" listen --config "$WORK/mctrackd.yaml" \
    --url 'udpm://239.255.76.67:7668?ttl=0' --count 1 --duration 0.3
  echo "ok: --config lcm section and objects"

  # SIGTERM: clean stop with the summary, exit 0, CSV complete up to the signal.
  "$MCTRACK" listen --csv "$WORK/term.csv" >"$WORK/term.txt" & local lpid=$!
  sleep 1
  kill -TERM $lpid
  local rc=0
  wait $lpid || rc=$?
  [ $rc -eq 0 ] || fail "listen exited $rc on SIGTERM"
  grep -qE '^  wand_2: [0-9]+ messages, [0-9.]+ Hz, TRACKING [0-9]+, LOST 0' "$WORK/term.txt" \
    || fail "no summary after SIGTERM: $(cat "$WORK/term.txt")"
  local rows
  rows=$(($(wc -l <"$WORK/term.csv") - 1))
  [ "$rows" -ge 20 ] || fail "only $rows rows in 1 s at 150 poses/s"
  check_csv "$WORK/term.csv" "$rows"
  echo "ok: SIGTERM summary, $rows rows"

  # pose_recorder.py: the Python receiver writes the same CSV, byte for byte.
  "$PY" "$REC" --types "$GEN" --url "$URL" --csv "$WORK/rec.csv" --count 12 --timeout 20 \
    || fail "pose_recorder.py failed"
  check_csv "$WORK/rec.csv" 12
  kill $pub 2>/dev/null || true
  wait $pub 2>/dev/null || true
  local err rc2=0
  err=$("$PY" "$REC" --types "$GEN" --url "$URL" --csv "$WORK/none.csv" --timeout 0.3 2>&1) || rc2=$?
  [ $rc2 -eq 1 ] && [[ $err == *"error: no pose on MCTRACK_POSE_.*"* ]] \
    || fail "pose_recorder without publisher: exit $rc2: $err"
  echo "ok: pose_recorder.py (and exit 1 when nothing arrives)"
}

if [ "${MCT_LISTEN_NETNS:-}" = 1 ]; then
  in_netns
  exit 0
fi

[ -x "$PUB" ] || fail "test helper not built: $PUB"
[ -f "$GEN/mctrack/__init__.py" ] || fail "generated python types missing: $GEN/mctrack"

# URL and config errors (no packets).
expect_fail "memq:// is in-process only" "$MCTRACK" listen --url memq:// --count 1
expect_fail "--url: 'tcpq://x': unsupported scheme" "$MCTRACK" listen --url tcpq://x
expect_fail "udpm:// needs an IPv4 multicast group" "$MCTRACK" listen --url udpm://10.1.2.3:7667
cat >"$WORK/bad.yaml" <<EOF
calibration: calibration.yaml
lcm:
  url: "$URL"
  pose_prefix: MCTRACK_POSE_
EOF
expect_fail "bad.yaml:4: lcm.pose_prefix: unknown key" "$MCTRACK" listen --config "$WORK/bad.yaml"
printf 'lcm:\n  url: "udpm://239.1.1.1:99999"\n' >"$WORK/port.yaml"
expect_fail "port.yaml:2: lcm.url: 'udpm://239.1.1.1:99999': port must be in 1..65535" \
  "$MCTRACK" listen --config "$WORK/port.yaml"
# Duplicate keys are refused (yaml-cpp kept one silently; listen used the last, mctrackd the
# first). With --url memq:// the old reader got as far as the memq error, without packets.
printf 'lcm:\n  status_channel: A\n  status_channel: B\n' >"$WORK/dup.yaml"
expect_fail "dup.yaml:3: lcm.status_channel: duplicate key (first on line 2)" \
  "$MCTRACK" listen --config "$WORK/dup.yaml" --url memq://
printf 'lcm: {status_channel: 1e400}\ncameras: [{x: 1, x: 2}]\n' >"$WORK/dup2.yaml"
expect_fail "dup2.yaml:2: cameras[0].x: duplicate key" "$MCTRACK" listen --config "$WORK/dup2.yaml" --url memq://

# compare_trajectory.py on a made-up trajectory: K = 10 frames of two objects moving 10 cm and
# 10 deg per frame; poses of frame_set_seq n show frame (3 + n) mod 10 with a 2 mm / 1 deg offset,
# one outlier (50 mm), one seq gap, a LOST and a SEARCHING row (not compared).
python3 - "$WORK" <<'PY'
import math, sys
w = sys.argv[1]
def quat(axis, deg):
    n = math.sqrt(sum(a * a for a in axis)); h = math.radians(deg) / 2
    return [math.cos(h)] + [math.sin(h) * a / n for a in axis]
def mul(a, b):
    return [a[0]*b[0]-a[1]*b[1]-a[2]*b[2]-a[3]*b[3], a[0]*b[1]+a[1]*b[0]+a[2]*b[3]-a[3]*b[2],
            a[0]*b[2]-a[1]*b[3]+a[2]*b[0]+a[3]*b[1], a[0]*b[3]+a[1]*b[2]-a[2]*b[1]+a[3]*b[0]]
def truth(f, obj):
    k = 1 if obj == "box" else -1
    return [0.1 * f, -0.05 * f * k, 1.0 + 0.02 * f], quat([1, 2, 3 * k], 10 * f)
with open(w + "/trajectory.csv", "w") as t:
    t.write("frame,t_ns,object,qw,qx,qy,qz,tx,ty,tz,rms_px,cameras,markers\n")
    for f in range(10):
        for obj in ("box", "wand"):
            p, q = truth(f, obj)
            t.write("%d,%d,%s,%s,%s,0.5,3,12\n" % (f, 1000 + 33333333 * f, obj,
                    ",".join("%.12f" % v for v in q), ",".join("%.12f" % v for v in p)))
dq = quat([0, 0, 1], 1.0)
with open(w + "/poses.csv", "w") as o:
    o.write("frame_set_seq,object,state,utime,x_m,y_m,z_m,qw,qx,qy,qz,rms_px,num_cameras,"
            "num_markers,exposure_mono_ns,arrival_mono_ns,detection_done_mono_ns,"
            "solve_done_mono_ns,publish_mono_ns\n")
    def row(seq, obj, state, p, q):
        o.write("%d,%s,%s,0,%s,0.2,3,12,0,0,0,0,0\n" % (seq, obj, state,
                ",".join("%.17g" % v for v in p + q)))
    for seq in range(5, 25):
        if seq == 12:
            continue  # a dropped frame set
        p, q = truth((3 + seq) % 10, "box")
        off = 0.050 if seq == 20 else 0.002
        row(seq, "box", "TRACKING", [p[0] + off, p[1], p[2]], mul(q, dq))
    p, q = truth((3 + 7) % 10, "wand")
    row(7, "wand", "TRACKING", [p[0], p[1], p[2] - 0.002], mul(dq, q))
    row(8, "wand", "LOST", [9, 9, 9], [1, 0, 0, 0])
    row(9, "wand", "SEARCHING", [0, 0, 0], [1, 0, 0, 0])
PY
python3 "$CMP" "$WORK/poses.csv" "$WORK/trajectory.csv" --first-frame 3 --period-frames 10 \
  --max-median-mm 2.5 --max-median-deg 1.1 --min-poses 20 --json "$WORK/cmp.json" \
  >"$WORK/cmp.txt" || fail "compare_trajectory failed: $(cat "$WORK/cmp.txt")"
cat "$WORK/cmp.txt"
# 20 compared errors: 19 x 2 mm + 50 mm; p95 = 2 + 0.05 * 48 (linear between the top two).
grep -qx 'poses 22 (LOST 1, SEARCHING 1, TRACKING 20), TRACKING 20, compared 20, no ground truth 0, seq gaps 1' \
  "$WORK/cmp.txt" || fail "counts line"
grep -qx 'position error mm: median 2.000 p95 4.400 max 50.000' "$WORK/cmp.txt" || fail "position"
grep -qx 'rotation error deg: median 1.000 p95 1.000 max 1.000' "$WORK/cmp.txt" || fail "rotation"
check_json "$WORK/cmp.json" 'j["seq_gaps_per_object"] == {"box": 1} and j["violations"] == [] and abs(j["position_mm"]["median"] - 2) < 1e-6' "compare json"
# Thresholds: each violated one gives exit 1; a wrong frame mapping gives large errors.
for args in "--max-median-mm 1.9" "--max-median-deg 0.9" "--min-poses 21" "--first-frame 4 --max-median-mm 10"; do
  rc=0
  # shellcheck disable=SC2086
  python3 "$CMP" "$WORK/poses.csv" "$WORK/trajectory.csv" --first-frame 3 --period-frames 10 \
    $args >"$WORK/cmp_bad.txt" || rc=$?
  [ $rc -eq 1 ] && grep -q '^FAIL: ' "$WORK/cmp_bad.txt" || fail "compare $args: exit $rc"
done
# The default K = largest ground-truth frame + 1 = 10.
python3 "$CMP" "$WORK/poses.csv" "$WORK/trajectory.csv" --first-frame 3 --max-median-mm 2.5 \
  >/dev/null || fail "default --period-frames"
echo "ok: compare_trajectory.py errors, thresholds"

# The Python receiver needs the shared venv (PyPI lcm 1.5.3; lib.bash, made under a lock).
lcm_venv

MCT_LISTEN_NETNS=1 timeout 120 unshare -n bash "$0" "$MCTRACK" "$SRC" \
  || fail "network-namespace part failed (see above)"
echo "ok: listen.sh"
