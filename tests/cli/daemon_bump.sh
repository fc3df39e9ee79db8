# Bumped-camera detection end to end: mctrackd on the simulated paper-replica rig (5 cameras at
# 0.9 m, 30 Hz, its ground-truth calibration) with the REFERENCE camera cam0 rendered 10 mm and
# 1 deg off its calibrated pose from trigger 120 on (MCTRACKD_TEST_SIM_MOVE_CAMERA). A second LCM
# implementation (PyPI lcm) records the poses and camera_health_t: cam0 must be reported SUSPECT
# on MCTRACK_CAMERA_HEALTH within 2 s of the move, no other camera ever, every pose after that
# without cam0, and the poses before and after the move must match the ground truth in the
# original world frame (the calibration's rig frame, cam0's old pose) within the bounds of
# daemon_e2e (median <= 0.5 mm, <= 0.2 deg). The journal and the status line say it in words.
# The same run serves the control socket (issue 11): after the move `mctrack record` goes
# through the running service (no second opening of the cameras), the session handed over is
# layout A that `mctrack recalibrate` reads, the service's copy is deleted, `mctrack snapshot`
# gets a picture and a focus figure, and a uid outside the group is refused.
# With tracker.auto_heal on (this run, not the MCT_BUMP_E2E one below, which heals by recording
# and recalibrating instead): cam0 is re-solved from the frame sets it was left out of, then
# used again without a restart: the journal says so, the healed calibration is written next to
# the installed one (which is unchanged) with cam0 within 1 mm / 0.1 deg of its new true pose,
# and the poses after the heal, again from all 5 cameras, match the ground truth in the original
# world frame within the same bounds. Then `mctrack install-healed` installs the healed file
# into the running service (the heal's change said per camera, the previous kept, the reload
# confirmed on the new calibration id; the poses after it still at the truth, from 5 cameras),
# refuses it a second time as stale once `mctrack rollback` put back the pre-heal calibration,
# byte for byte.
source "$(dirname "$0")/lib.bash"
daemon_lcm_python
FPS=30
MOVE=120     # trigger of the move: 4 s in, after the 2 s warm-up below
# The move at 4 s, reported by ~4.5 s, healed at ~9.5 s (120 + 30 frame sets at 30 Hz,
# CameraHealOptions), >= 2 s of live healed poses, then the healed file installed (the reload
# confirmed within 0.02-3 s, load 8-17) and 2.5 s of poses on it, then SIGTERM (~15 s); the
# recording's hand-over runs meanwhile. RUN_S bounds it.
RUN_S=20
# MCT_BUMP_E2E=1 (ctest cli.daemon_bump_chain since session 14; 30-34 s; cam0 at 0.48-0.80 of
# its 1 mm, docs/benchmarks.md, session 13): the issue's whole chain, a
# 3.5 s recording of 90 distinct scene frames (30 give a recalibration ~1 mm off) installed
# with `recalibrate --install` (the unmoved cameras found: cam0 moved, cam1-cam4 unchanged;
# the frame kept on the object's poses:
# --frame-on-poses, docs/benchmarks.md: 0.012-0.015 mm median after the reload, the unmoved
# cameras 0.1-1 mm off, the steep views' size left free by the mapper), the service
# reloaded, cam0 checked against its new true pose (1 mm / 0.1 deg) and the poses on the new
# calibration against the ground truth in the original world frame (0.5 mm / 0.2 deg).
E2E=${MCT_BUMP_E2E:-0}
[ "$E2E" = 1 ] && RUN_S=19  # >= 2 s of poses after the reload also at load 12 (39 poses in 17 s once)
HEAL=true
[ "$E2E" = 1 ] && HEAL=false
K=30  # distinct scene frames (preloaded, cycled)
[ "$E2E" = 1 ] && K=90
SLOW=1
[ -n "${MCT_SANITIZER:-}" ] && SLOW=5
"$MCTRACK" simulate --preset paper-r0.9 --seed 1 --frames $K --no-images --corners exact \
  --out "$WORK/s" >/dev/null
cp "$WORK/s/gt/calibration.yaml" "$WORK/calibration.yaml"  # the installed one, replaced below
{
  echo "calibration: $WORK/calibration.yaml"
  echo "log_level: debug"
  echo "control: {socket: $WORK/run/control.sock, group: root}"
  # A 2 s warm-up (60 sets at 30 Hz) instead of the default 300 sets: a test of seconds.
  echo "tracker: {auto_heal: $HEAL, bump_detector: {warmup_samples: 60}}"
  echo "cameras:"
  for c in cam0 cam1 cam2 cam3 cam4; do
    echo "  - {id: $c, backend: sim, params: {preset: paper-r0.9, fps: $FPS, preload_frames: $K, seed: 1}}"
  done
} > "$WORK/mctrackd.yaml"
"$D" --check-config "$WORK/mctrackd.yaml" >/dev/null || fail "config refused"
# The socket's folder is reachable by anyone (as /run/mctrack is), so the refusal of `nobody`
# below is the socket's own mode and group, not a closed parent folder.
mkdir -p "$WORK/run" "$WORK/state"
# The truth after the move: the sim hook's bump (move_camera.py's convention) applied to cam0.
python3 "$SRC/tests/cli/move_camera.py" "$WORK/s/gt/calibration.yaml" "$WORK/moved_truth.yaml" 0 10 1
chmod 0711 "$WORK"
chmod 0755 "$WORK/run"
REC_S=1.5  # the recording through the service
[ "$E2E" = 1 ] && REC_S=3.5
export PY D GEN WORK RUN_S SRC SLOW MOVE MCTRACK E2E REC_S
timeout $((120 * SLOW)) unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  "$PY" "$SRC/tests/lcm/pose_recorder.py" --types "$GEN" --csv "$WORK/poses.csv" \
    --health-csv "$WORK/health.csv" --timeout $((RUN_S + 60 * SLOW)) --ready "$WORK/ready" &
  rec=$!
  for _ in $(seq 100); do [ -f "$WORK/ready" ] && break; sleep 0.1; done
  [ -f "$WORK/ready" ] || { echo "FAIL: python subscriber did not start" >&2; exit 1; }
  MCTRACKD_TEST_SIM_MOVE_CAMERA=0:$MOVE:10:1 STATE_DIRECTORY="$WORK/state" "$D" \
    --config "$WORK/mctrackd.yaml" --run-for "$RUN_S" 2>"$WORK/log" &
  daemon=$!
  # The socket opens once the service is built (preloaded frames first: > 5 s at load ~19).
  for _ in $(seq $((600 * SLOW))); do [ -S "$WORK/run/control.sock" ] && break; sleep 0.05; done
  [ -S "$WORK/run/control.sock" ] || { echo "FAIL: no control socket after $((30 * SLOW)) s" >&2; exit 1; }
  setpriv --reuid=65534 --regid=65534 --clear-groups "$MCTRACK" snapshot \
    --socket "$WORK/run/control.sock" --camera cam0 --out /tmp/never.png \
    >"$WORK/nobody.out" 2>"$WORK/nobody.err" && echo "nobody was served" >"$WORK/nobody.err.bad"
  # Record once the move is reported: every frame set of the session shows cam0 moved.
  for _ in $(seq 200); do grep -q "appears to have moved" "$WORK/log" && break; sleep 0.05; done
  "$MCTRACK" record --config "$WORK/mctrackd.yaml" --out "$WORK/session" --duration $REC_S \
    >"$WORK/record.out" 2>"$WORK/record.err" || echo "exit $?" >"$WORK/record.failed"
  "$MCTRACK" snapshot --config "$WORK/mctrackd.yaml" --camera cam2 --out "$WORK/cam2.png" \
    >"$WORK/snapshot.out" 2>&1 || echo "exit $?" >"$WORK/snapshot.failed"
  date +%s%6N >"$WORK/install_us"
  if [ "$E2E" != 1 ]; then
    # The heal, then its file installed into the running service (reloaded, new id confirmed).
    for _ in $(seq $((200 * SLOW))); do grep -q "auto-heal: cam0 healed" "$WORK/log" && break; sleep 0.05; done
    sleep 2.8  # >= 60 poses (2 s at 30 Hz) of the live heal first
    date +%s%6N >"$WORK/install_us"
    "$MCTRACK" install-healed --config "$WORK/mctrackd.yaml" --reload-timeout $((5 * SLOW)) \
      >"$WORK/install_healed.txt" 2>&1 || echo "exit $?" >"$WORK/install.failed"
    date +%s%6N >"$WORK/reloaded_us"
    sleep 2.5  # >= 60 poses on the installed file
    kill -TERM $daemon
  fi
  if [ "$E2E" = 1 ]; then
    # Installed in the installed rig frame (the cameras that did not move found, not given:
    # each judged on its rotation and lateral position, its distance along its line of sight,
    # which the corner bias of the detector on the rendered images shifts by up to 0.2 %, to
    # 0.4 % of its working distance, docs/benchmarks.md; the frame kept on the poses of the object),
    # reloaded.
    "$MCTRACK" recalibrate "$WORK/session/detections.jsonl" --install --config "$WORK/mctrackd.yaml" \
      --frame-on-poses --no-held-out --reload-timeout $((5 * SLOW)) \
      >"$WORK/install.txt" 2>&1 || echo "exit $?" >"$WORK/install.failed"
    date +%s%6N >"$WORK/reloaded_us"
  fi
  rc=0
  wait $daemon || rc=$?
  sleep 0.5; kill -INT $rec; wait $rec || true
  exit $rc
' || fail "mctrackd or the subscriber failed: $(tail -5 "$WORK/log" 2>/dev/null)"
# --- The recording through the service, the snapshot, the refused outsider.
[ ! -f "$WORK/record.failed" ] || fail "record through the service: $(cat "$WORK/record.failed"): $(tail -3 "$WORK/record.err")"
grep -q "^record: through the running mctrackd ($WORK/run/control.sock)" "$WORK/record.err" ||
  fail "record did not go through the service: $(head -3 "$WORK/record.err")"
grep -q "^record: [0-9]* sets | cam0 " "$WORK/record.err" || fail "no progress from the service: $(cat "$WORK/record.err")"
grep -q "^stopped: --duration reached" "$WORK/record.out" || fail "record: $(cat "$WORK/record.out")"
grep "^recorded " "$WORK/record.out"
grep -q "record: handed over and deleted $WORK/state/sessions/record-" "$WORK/log" || fail "no hand-over in the journal"
[ -z "$(ls -A "$WORK/state/sessions")" ] || fail "the service kept its copy: $(ls "$WORK/state/sessions")"
rc=0
"$MCTRACK" recalibrate "$WORK/session" --dictionary DICT_4X4_50 --marker-size 0.04 \
  --out "$WORK/recal" >"$WORK/recal.txt" 2>&1 || rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "recalibrate of the service's session: exit $rc: $(tail -3 "$WORK/recal.txt")"
[ -s "$WORK/recal/calibration.yaml" ] || fail "recalibrate wrote no calibration"
echo "ok: recorded through mctrackd, $(ls "$WORK/session/0" | grep -c png) frame sets, recalibrated (exit $rc)"
[ ! -f "$WORK/snapshot.failed" ] || fail "snapshot: $(cat "$WORK/snapshot.out")"
grep -E "^cam2: [1-9][0-9]* markers, edge width [0-9.]+ px" "$WORK/snapshot.out" || fail "snapshot: $(cat "$WORK/snapshot.out")"
python3 -c "import sys; d=open(sys.argv[1],'rb').read(8); sys.exit(d != b'\x89PNG\r\n\x1a\n')" "$WORK/cam2.png" ||
  fail "snapshot wrote no PNG"
[ ! -f "$WORK/nobody.err.bad" ] || fail "uid nobody was served: $(cat "$WORK/nobody.out")"
grep -q "control.sock: Permission denied" "$WORK/nobody.err" || fail "nobody: $(cat "$WORK/nobody.err")"
echo "ok: uid 65534 refused: $(head -c 120 "$WORK/nobody.err")"
# check_cam0 CALIBRATION WHAT: its cam0 within 1 mm / 0.1 deg of cam0's new true pose.
check_cam0() {
python3 - "$1" "$WORK/moved_truth.yaml" "$2" <<'PY'
import math, re, sys
def cam0(path):
    for line in open(path):
        m = re.match(r"^\s*rig_from_camera: \{q: \[([^\]]*)\], t: \[([^\]]*)\]\}", line)
        if m:
            return [float(v) for v in m.group(1).split(",")], [float(v) for v in m.group(2).split(",")]
(qa, ta), (qb, tb) = cam0(sys.argv[1]), cam0(sys.argv[2])
mm = 1e3 * math.dist(ta, tb)
dot = abs(sum(a * b for a, b in zip(qa, qb)))
deg = math.degrees(2 * math.acos(min(1.0, dot)))
print("%s cam0 vs its new true pose: %.3f mm, %.4f deg (bounds 1 mm, 0.1 deg)" % (sys.argv[3], mm, deg))
sys.exit(0 if mm <= 1.0 and deg <= 0.1 else 1)
PY
}
grep -E "appears to have moved|no longer appears" "$WORK/log" || fail "the journal does not say cam0 moved"
grep -E "status: .*cam0 appears to have moved: [0-9.]+ px above its baseline for [0-9.]+ s" \
  "$WORK/log" >/dev/null || fail "the status line does not say cam0 moved"
# Latency, false alarms, exclusion, accuracy before / after (the first pose of a set >= MOVE
# gives the move's time on the same clock as the health messages' utime).
"$PY" - "$WORK" "$MOVE" "$K" "$E2E" "$HEAL" <<'PY' || fail "bumped-camera detection (see above)"
import csv, sys
work, move, k = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
poses = list(csv.DictReader(open(work + "/poses.csv")))
health = list(csv.DictReader(open(work + "/health.csv")))
move_us = min(int(p["utime"]) for p in poses if int(p["frame_set_seq"]) >= move)
suspect = [h for h in health if h["camera_id"] == "cam0" and h["state"] == "2"]
if not suspect:
    sys.exit("FAIL: cam0 never reported SUSPECT on MCTRACK_CAMERA_HEALTH")
first = min(suspect, key=lambda h: int(h["utime"]))
latency_s = (int(first["utime"]) - move_us) * 1e-6
since_s = (int(first["suspect_since_utime"]) - move_us) * 1e-6
others = max(int(h["alarms"]) for h in health if h["camera_id"] != "cam0")
early = [h for h in health if h["camera_id"] == "cam0" and h["state"] == "2" and int(h["utime"]) < move_us]
print("cam0 reported SUSPECT %.3f s after the move (change point %+.3f s); other cameras' alarms %d;"
      " message: %s" % (latency_s, since_s, others, first["message"]))
ok = 0 <= latency_s <= 2.0 and others == 0 and not early
# After the report every pose is solved without cam0 (at most 4 of the 5 cameras) until the
# recording is installed (E2E) or the heal (cam0 reported OK again, at once) re-admits it.
install_us = int(open(work + "/install_us").read())
reloaded_us = int(open(work + "/reloaded_us").read())
heal = sys.argv[5] == "true"
ok_again = [int(h["utime"]) for h in health if h["camera_id"] == "cam0" and h["state"] == "1"
            and int(h["utime"]) > int(first["utime"])]
healed_us = min(ok_again) if ok_again else None
if heal:
    if healed_us is None:
        sys.exit("FAIL: cam0 was not healed (never OK again after SUSPECT)")
    alarms0 = max(int(h["alarms"]) for h in health if h["camera_id"] == "cam0")
    print("cam0 healed %.2f s after the move (%.2f s after the report); its alarms %d"
          % ((healed_us - move_us) * 1e-6, (healed_us - int(first["utime"])) * 1e-6, alarms0))
    ok = ok and alarms0 == 1
    install_us = min(install_us, healed_us)
def published_us(p):  # a pose's utime is its exposure; the health message's, its publication
    return int(p["utime"]) + (int(p["publish_mono_ns"]) - int(p["exposure_mono_ns"])) // 1000
# Up to the heal by publication: the set whose solve applied the heal is published after the OK
# health message and without cam0, the next one with it; by exposure a set exposed before the
# OK message but solved after the heal (the pipeline a frame behind, under load) would count.
after = [p for p in poses
         if int(first["utime"]) + 100000 < int(p["utime"]) and published_us(p) < install_us]
with_cam0 = [p for p in after if p["state"] == "TRACKING" and int(p["num_cameras"]) > 4]
print("%d poses after the report, %d with 5 cameras" % (len(after), len(with_cam0)))
ok = ok and len(after) >= 60 and not with_cam0
def write(rows, name):  # for compare_trajectory.py below
    with open("%s/%s.csv" % (work, name), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(poses[0].keys()))
        w.writeheader()
        w.writerows(rows)
write([p for p in poses if int(p["frame_set_seq"]) < move], "before")
write(after, "after")
if heal:  # back on all 5 cameras, every pose: live, then on the installed healed file
    installed_us = int(open(work + "/install_us").read())
    healed = [p for p in poses if healed_us + 500000 < int(p["utime"]) < installed_us]
    write(healed, "healed")
    five = [p for p in healed if p["state"] == "TRACKING" and int(p["num_cameras"]) == 5]
    print("%d poses after the heal, %d with 5 cameras" % (len(healed), len(five)))
    ok = ok and len(healed) >= 15 and len(five) == len(healed)
    reloaded = [p for p in poses if int(p["utime"]) > reloaded_us]
    write(reloaded, "installed")
    five = [p for p in reloaded if p["state"] == "TRACKING" and int(p["num_cameras"]) == 5]
    print("%d poses on the installed healed file, %d with 5 cameras" % (len(reloaded), len(five)))
    ok = ok and len(reloaded) >= 60 and len(five) == len(reloaded)
if sys.argv[4] == "1":  # on the recalibration installed in the old world frame
    reloaded = [p for p in poses if int(p["utime"]) > reloaded_us + 500000]
    write(reloaded, "reloaded")
    back = [p for p in reloaded if p["state"] == "TRACKING" and int(p["num_cameras"]) == 5]
    print("%d poses on the installed recalibration, %d of them with cam0 back (5 cameras)"
          % (len(reloaded), len(back)))
sys.exit(0 if ok else 1)
PY
if [ "$E2E" = 1 ]; then
# --- The recalibration installed in the old world frame: cam0 within 1 mm / 0.1 deg of its
# new true pose, and the service tracking on it in the same world frame (below: "reloaded").
[ ! -f "$WORK/install.failed" ] || fail "recalibrate --install: $(cat "$WORK/install.failed"): $(tail -5 "$WORK/install.txt")"
sed -n '/^cameras against/,/^world frame/p' "$WORK/install.txt"
grep -E "^cam[0-4] (moved|unchanged)|reports calibration" "$WORK/install.txt" || true
grep -q "^cameras against the installed calibration (its frame, aligned on 4 of 5: unique):" \
  "$WORK/install.txt" || fail "the four unmoved cameras were not found: $(grep -A6 "^cameras against" "$WORK/install.txt")"
grep -qE "^cam0 moved (9|10)\.[0-9] mm, (0\.9|1\.0)[0-9] deg$" "$WORK/install.txt" || fail "cam0 not found moved"
[ "$(grep -cE "^cam[1-4] unchanged: " "$WORK/install.txt")" = 4 ] || fail "cam1-cam4 not all unchanged"
grep -q "installed $WORK/calibration.yaml (calibration [0-9a-f]*, in the installed rig frame)" \
  "$WORK/install.txt" || fail "not installed in the installed frame: $(grep -i install "$WORK/install.txt")"
grep -q "reports calibration" "$WORK/install.txt" || fail "the reload was not confirmed: $(tail -3 "$WORK/install.txt")"
check_cam0 "$WORK/calibration.yaml" recalibrated || fail "cam0 is not at its new true pose"
# The world frame after the reload: the bounds of before / after (daemon_e2e's).
"$PY" "$SRC/tests/lcm/compare_trajectory.py" "$WORK/reloaded.csv" "$WORK/s/gt/trajectory.csv" \
  --period-frames $K --max-median-mm 0.5 --max-median-deg 0.2 --min-poses 60 \
  --json "$WORK/cmp_reloaded.json" || fail "poses on the installed recalibration are not in the world frame"
fi
parts="before after"
if [ "$HEAL" = true ]; then
  parts="before after healed"
  grep -E "auto-heal: cam0 healed: moved [0-9.]+ mm, [0-9.]+ deg; .* written to $WORK/calibration.healed.yaml \(the installed $WORK/calibration.yaml unchanged\)" \
    "$WORK/log" || fail "the journal does not say cam0 was healed: $(grep auto-heal "$WORK/log")"
  # Until install-healed (below) the installed file was as copied: it is what that kept.
  cmp -s "$WORK/calibration.yaml.prev" "$WORK/s/gt/calibration.yaml" || fail "the installed calibration was written"
  grep -q "^# Healed by mctrackd" "$WORK/calibration.healed.yaml" || fail "the healed file has no record"
  grep -q "^#   .* cam0 moved [0-9.]* mm" "$WORK/calibration.healed.yaml" || fail "no record of cam0's heal"
  check_cam0 "$WORK/calibration.healed.yaml" healed || fail "the healed cam0 is not at its new true pose"
  # Installed into the running service: what changed, the reload on the healed file's id.
  [ ! -f "$WORK/install.failed" ] || fail "install-healed: $(cat "$WORK/install.failed"): $(tail -5 "$WORK/install_healed.txt")"
  cat "$WORK/install_healed.txt"
  grep -q "^heal: .* cam0 moved [0-9.]* mm" "$WORK/install_healed.txt" || fail "install-healed: no heal record"
  grep -Eq "^cam0 moved (9\.[5-9]|10\.[0-4]) mm, (0\.9[5-9]|1\.0[0-5]) deg \(healed\)$" "$WORK/install_healed.txt" ||
    fail "install-healed: cam0's change not said: $(cat "$WORK/install_healed.txt")"
  [ "$(grep -c " moved " "$WORK/install_healed.txt")" = 2 ] || fail "install-healed: another camera moved"
  id=$(sed -n "s|^installed $WORK/calibration.yaml (calibration \([0-9a-f]*\), healed from .*; previous kept as $WORK/calibration.yaml.prev$|\1|p" "$WORK/install_healed.txt")
  [ -n "$id" ] || fail "install-healed: no install line"
  cmp -s "$WORK/calibration.yaml" "$WORK/calibration.healed.yaml" || fail "the healed file was not installed"
  grep -q "mctrackd reports calibration $id" "$WORK/install_healed.txt" || fail "install-healed: no reload on $id"
  parts="$parts installed"
  # Rolled back: the pre-heal calibration again, byte for byte (the heal's base: installable
  # again); once another calibration is installed the healed file is stale.
  "$MCTRACK" rollback --config "$WORK/mctrackd.yaml" --no-reload >/dev/null || fail "rollback"
  cmp -s "$WORK/calibration.yaml" "$WORK/s/gt/calibration.yaml" || fail "rollback did not restore the pre-heal file"
  cp "$WORK/recal/calibration.yaml" "$WORK/calibration.yaml"
  expect_fail "now (installed or rolled back since the heal): stale" \
    "$MCTRACK" install-healed --config "$WORK/mctrackd.yaml" --no-reload
  cmp -s "$WORK/calibration.yaml" "$WORK/recal/calibration.yaml" || fail "a stale heal was installed"
  # The heal's progress in the status line and the journal.
  grep -Eq "status: .*cam0 appears to have moved: .*; cam0 healing: [0-9]+ of 150 frame sets" "$WORK/log" ||
    fail "no heal progress in the status line"
  grep -q "auto-heal: cam0 healing: collecting 150 frame sets" "$WORK/log" || fail "no heal start in the journal"
  echo "ok: installed the healed file into the running service, rolled back, stale refused"
fi
for part in $parts; do
  "$PY" "$SRC/tests/lcm/compare_trajectory.py" "$WORK/$part.csv" "$WORK/s/gt/trajectory.csv" \
    --period-frames $K --max-median-mm 0.5 --max-median-deg 0.2 --min-poses 60 \
    --json "$WORK/cmp_$part.json" || fail "poses $part the move do not match the ground truth"
done
echo PASS
