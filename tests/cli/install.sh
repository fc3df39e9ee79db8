# mctrack recalibrate --install and mctrack rollback (docs/maintenance.md), without a service:
# a first install takes the recalibration's own frame; after the reference camera (cam0) of the
# simulated rig moved 10 mm / 1 deg, the next install finds it moved (the others kept), keeps
# the installed rig frame, puts cam0 within 1 mm / 0.1 deg of its new true pose in the old frame
# and keeps the previous file; rollback restores it byte for byte (twice: undone); a failed
# certificate and a symlinked target are refused with the file untouched; kill -9 at each
# install step and at random moments always leaves the old file or the new one, whole.
# `mctrack install-healed` (auto-heal's STEM.healed.yaml, written here as mctrackd writes it:
# the installed file with cam1 shifted, its header naming the installed id): the change said,
# installed with the previous kept, rollback restores it; without the header line, from another
# calibration (stale) or with a camera missing: refused, the installed file untouched.
# The running-service part (SIGHUP, calibration id): tests/cli/install_reload.sh and, for
# install-healed, tests/cli/daemon_bump.sh.
source "$(dirname "$0")/lib.bash"
SIM=(--corners exact --corner-noise 0.2 --no-images --frames 240)
REC=(--no-held-out --threads 1)  # 1 thread: bit-for-bit the same result on each run
"$MCTRACK" simulate --preset rig3 --seed 5 "${SIM[@]}" --out "$WORK/a" >/dev/null
python3 "$SRC/tests/cli/move_camera.py" "$WORK/a/scene.yaml" "$WORK/moved.yaml" 0 10 1
"$MCTRACK" simulate --scene "$WORK/moved.yaml" --seed 6 "${SIM[@]}" --out "$WORK/b" >/dev/null
ETC=$WORK/etc
mkdir "$ETC"
printf 'calibration: calibration.yaml\nlcm: {url: "memq://"}\ncameras:\n  - {id: cam0, backend: sim, params: {preset: rig3}}\n' >"$ETC/mctrackd.yaml"
CAL=$ETC/calibration.yaml
install() { "$MCTRACK" recalibrate "$1" --install --config "$ETC/mctrackd.yaml" "${REC[@]}" "${@:2}"; }
# The same as a plain command, so that $! is mctrack itself (a killed function's subshell would
# leave mctrack running).
INSTALL_B=("$MCTRACK" recalibrate "$WORK/b/detections.jsonl" --install --config "$ETC/mctrackd.yaml" "${REC[@]}" --no-reload)

# First install: no frame to keep; no service running: said, exit 0.
install "$WORK/a/detections.jsonl" >"$WORK/first.txt" || fail "first install: $(cat "$WORK/first.txt")"
grep -q "first install: its own rig frame" "$WORK/first.txt" || fail "first: $(tail -3 "$WORK/first.txt")"
grep -q "no mctrackd is running with" "$WORK/first.txt" || fail "no-service line missing"
[ ! -e "$CAL.prev" ] || fail "a first install has no previous"
cp "$CAL" "$WORK/v1.yaml"

# The reference camera moved: found, the frame kept.
install "$WORK/b/detections.jsonl" >"$WORK/second.txt" || fail "second install: $(tail -5 "$WORK/second.txt")"
sed -n '/^cameras against/,/^object/p' "$WORK/second.txt"
grep -qE "^cam0 moved (9|10)\.[0-9] mm, (0\.9|1\.0)[0-9] deg$" "$WORK/second.txt" || fail "cam0 not reported moved"
grep -qE "^  cam1 +kept " "$WORK/second.txt" && grep -qE "^  cam2 +kept " "$WORK/second.txt" || fail "cam1/cam2 not kept"
grep -qE "^  marker 7 +kept " "$WORK/second.txt" || fail "no per-marker comparison"
grep -q "in the installed rig frame); previous kept as $CAL.prev" "$WORK/second.txt" || fail "install line"
cmp -s "$CAL.prev" "$WORK/v1.yaml" || fail "the previous calibration was not kept as it was"
grep -q "^rig_frame: kept$" "$CAL" || fail "no rig_frame: kept"
cp "$CAL" "$WORK/v2.yaml"
# cam0 in the OLD world frame: its true pose there is gt_a(cam1) gt_b(cam1)^-1 gt_b(cam0) (cam1
# did not move); cam1 and cam2 against gt_a (printed). Both calibrations' errors count.
python3 - "$WORK/a/gt/calibration.yaml" "$WORK/b/gt/calibration.yaml" "$CAL" "$WORK/v1.yaml" <<'PY'
import math, sys, yaml
def load(p):
    return {c["id"]: (c["rig_from_camera"]["q"], c["rig_from_camera"]["t"]) for c in yaml.safe_load(open(p))["cameras"]}
def qmul(a, b):
    aw, ax, ay, az = a; bw, bx, by, bz = b
    return [aw*bw-ax*bx-ay*by-az*bz, aw*bx+ax*bw+ay*bz-az*by, aw*by-ax*bz+ay*bw+az*bx, aw*bz+ax*by-ay*bx+az*bw]
def rot(q, v): return qmul(qmul(q, [0.0] + list(v)), [q[0], -q[1], -q[2], -q[3]])[1:]
def mul(a, b): return (qmul(a[0], b[0]), [x + y for x, y in zip(rot(a[0], b[1]), a[1])])
def inv(a):
    qi = [a[0][0], -a[0][1], -a[0][2], -a[0][3]]
    return (qi, [-x for x in rot(qi, a[1])])
def err(a, b):
    d = mul(inv(a), b)
    return math.dist(a[1], b[1]) * 1e3, 2 * math.degrees(math.acos(min(1.0, abs(d[0][0]))))
ga, gb, new, old = (load(p) for p in sys.argv[1:])
truth0 = mul(mul(ga["cam1"], inv(gb["cam1"])), gb["cam0"])
bad = []
for cam, truth in (("cam0", truth0), ("cam1", ga["cam1"]), ("cam2", ga["cam2"])):
    mm, deg = err(new[cam], truth)
    mm1, deg1 = err(old[cam], ga[cam])
    print("%s: installed %.3f mm, %.4f deg from its true pose in the old frame (first install: %.3f mm, %.4f deg)" % (cam, mm, deg, mm1, deg1))
    # The requirement is the moved camera's; the others are printed (their error is the
    # recalibrations' own, ~0.3-1.1 mm on this rig: docs/benchmarks.md), and "kept" above checks
    # that they stayed where the installed calibration had them.
    if cam == "cam0" and (mm > 1.0 or deg > 0.1): bad.append(cam)
sys.exit("FAIL: beyond 1 mm / 0.1 deg: %s" % bad if bad else 0)
PY

# Rollback: byte for byte, and a second one undoes it.
"$MCTRACK" rollback --config "$ETC/mctrackd.yaml" >"$WORK/rb.txt" || fail "rollback: $(cat "$WORK/rb.txt")"
cmp -s "$CAL" "$WORK/v1.yaml" && cmp -s "$CAL.prev" "$WORK/v2.yaml" || fail "rollback did not restore v1"
grep -q "rolled back $CAL to the previous calibration" "$WORK/rb.txt" || fail "rollback line"
"$MCTRACK" rollback --config "$ETC/mctrackd.yaml" >/dev/null || fail "second rollback"
cmp -s "$CAL" "$WORK/v2.yaml" && cmp -s "$CAL.prev" "$WORK/v1.yaml" || fail "second rollback did not undo"
echo "ok: rollback restores byte for byte, twice undoes"

# A failed certificate (cam1's fy 20 % wrong in the header) is refused: exit 3, nothing changed.
python3 - "$WORK/b/detections.jsonl" "$WORK/bad.jsonl" <<'PY'
import json, sys
lines = open(sys.argv[1]).read().split("\n")
h = json.loads(lines[0]); h["cameras"][1]["K"][1] *= 1.2; lines[0] = json.dumps(h)
open(sys.argv[2], "w").write("\n".join(lines))
PY
rc=0
"$MCTRACK" recalibrate "$WORK/bad.jsonl" --install --config "$ETC/mctrackd.yaml" --no-held-out \
  >/dev/null 2>"$WORK/bad.err" || rc=$?
[ $rc -eq 3 ] || fail "failed certificate: exit $rc, want 3: $(tail -2 "$WORK/bad.err")"
tail -n 1 "$WORK/bad.err" | grep -q "certificate failed: .*; NOT installed (--accept-failed installs it anyway)" ||
  fail "refusal message: $(tail -1 "$WORK/bad.err")"
cmp -s "$CAL" "$WORK/v2.yaml" && cmp -s "$CAL.prev" "$WORK/v1.yaml" || fail "a refused install changed files"
echo "ok: failed certificate refused: $(tail -n 1 "$WORK/bad.err")"
# A symlinked target: refused before the work, neither the link nor its file touched.
mkdir "$WORK/etc2" && cp "$WORK/v2.yaml" "$WORK/etc2/real.yaml"
ln -s real.yaml "$WORK/etc2/calibration.yaml"
cp "$ETC/mctrackd.yaml" "$WORK/etc2/mctrackd.yaml"
expect_fail "is a symbolic link" "$MCTRACK" recalibrate "$WORK/b/detections.jsonl" --install \
  --config "$WORK/etc2/mctrackd.yaml"
[ -L "$WORK/etc2/calibration.yaml" ] && cmp -s "$WORK/etc2/real.yaml" "$WORK/v2.yaml" || fail "link touched"
expect_fail "is a symbolic link" "$MCTRACK" rollback --config "$WORK/etc2/mctrackd.yaml" --no-reload
rm "$WORK/etc2/calibration.yaml" && mv "$WORK/etc2/real.yaml" "$WORK/etc2/calibration.yaml"
expect_fail "no previous version" "$MCTRACK" rollback --config "$WORK/etc2/mctrackd.yaml" --no-reload
expect_fail "--out DIR" "$MCTRACK" recalibrate "$WORK/b/detections.jsonl"
# What mctrackd could not use is not installed: an object the config tracks, a camera it runs.
echo "objects: [box]" >>"$WORK/etc2/mctrackd.yaml"
cp "$WORK/etc2/calibration.yaml" "$WORK/etc2.yaml"
expect_fail "the config tracks object 'box', the new calibration maps 'object' (--object-id names it)" \
  "$MCTRACK" recalibrate "$WORK/b/detections.jsonl" --install --config "$WORK/etc2/mctrackd.yaml" "${REC[@]}"
sed -i 's/^objects: \[box\]$/  - {id: cam7, backend: sim, params: {preset: rig3}}/' "$WORK/etc2/mctrackd.yaml"
expect_fail "the config's camera 'cam7' is not in the new calibration" \
  "$MCTRACK" recalibrate "$WORK/b/detections.jsonl" --install --config "$WORK/etc2/mctrackd.yaml" "${REC[@]}"
cmp -s "$WORK/etc2/calibration.yaml" "$WORK/etc2.yaml" && [ ! -e "$WORK/etc2/calibration.yaml.prev" ] ||
  fail "a refused install changed files"

# No consensus: the installed cam1 and cam2 displaced differently (20 mm / 2 deg each, so that no
# two cameras agree on an alignment): refused, nothing changed; --align-on cam0 then installs.
python3 "$SRC/tests/cli/move_camera.py" "$WORK/v2.yaml" "$WORK/x.yaml" 1 20 2
python3 "$SRC/tests/cli/move_camera.py" "$WORK/x.yaml" "$CAL" 2 -20 -2
cp "$CAL" "$WORK/v3.yaml"
expect_fail "no two cameras agree on where the installed rig frame is" install "$WORK/b/detections.jsonl"
cmp -s "$CAL" "$WORK/v3.yaml" || fail "a refused install changed the file"
install "$WORK/b/detections.jsonl" --align-on cam0 >"$WORK/align.txt" || fail "--align-on: $(tail -3 "$WORK/align.txt")"
grep -qE "^cam1 moved (19|20)\.[0-9] mm" "$WORK/align.txt" && grep -qE "^cam2 moved (19|20)\.[0-9] mm" "$WORK/align.txt" ||
  fail "--align-on cam0: $(sed -n '/^cameras against/,/^object/p' "$WORK/align.txt")"
grep -q "aligned on 1 of 3: given" "$WORK/align.txt" || fail "--align-on not said"
cmp -s "$CAL.prev" "$WORK/v3.yaml" || fail "--align-on: previous not kept"
echo "ok: no consensus refused, --align-on cam0 installs: $(grep -E '^cam[12] moved' "$WORK/align.txt" | tr '\n' ' ')"
# The unmoved cameras found on the detector's own corners: a session recorded through mctrackd
# on the sim backend's rendered images (paper-r0.9 seed 1, 24 frame sets, cam0 moved 10 mm /
# 1 deg: tests/cli/daemon_bump.sh with MCT_BUMP_E2E=1), installed over the ground truth. The
# corner bias puts the unmoved cameras 0.2-2.0 mm nearer along their line of sight: found
# without --align-on (cam0 moved, cam1-cam4 unchanged); with no size bias allowed
# (--size-bias-bound 0) and every view's size fitted (--max-view-angle 0, the mapper before the
# steep views' size was left free: its depths carry the whole bias) only cam1 and cam2 agree, a
# minority of the five: refused. (With the default mapper and bound 0, 3 of 5 agree and cam3 is
# called moved by 2.8 mm: the bias left is smaller, not gone.)
"$MCTRACK" simulate --preset paper-r0.9 --seed 1 --frames 1 --no-images --corners exact --out "$WORK/p" >/dev/null
mkdir "$WORK/etc3" && cp "$WORK/p/gt/calibration.yaml" "$WORK/etc3/calibration.yaml"
cp "$ETC/mctrackd.yaml" "$WORK/etc3/mctrackd.yaml"
SERVICE=$SRC/tests/data/install/service_session_cam0_moved.jsonl
"$MCTRACK" recalibrate "$SERVICE" --install --config "$WORK/etc3/mctrackd.yaml" "${REC[@]}" --no-reload \
  >"$WORK/service.txt" 2>&1 || fail "service session: $(tail -3 "$WORK/service.txt")"
grep -E "^cam[0-4] (moved|unchanged)" "$WORK/service.txt"
grep -q "aligned on 4 of 5: unique" "$WORK/service.txt" && grep -qE "^cam0 moved (9|10)\.[0-9] mm, (0\.9|1\.0)[0-9] deg$" "$WORK/service.txt" &&
  [ "$(grep -cE "^cam[1-4] unchanged: " "$WORK/service.txt")" = 4 ] || fail "service session: $(grep -A6 "^cameras against" "$WORK/service.txt")"
cp "$WORK/p/gt/calibration.yaml" "$WORK/etc3/calibration.yaml"
"$MCTRACK" recalibrate "$SERVICE" --install --config "$WORK/etc3/mctrackd.yaml" "${REC[@]}" --no-reload \
  --size-bias-bound 0 --max-view-angle 0 >"$WORK/service0.txt" 2>&1 || true
! grep -q "aligned on 4 of 5" "$WORK/service0.txt" || fail "--size-bias-bound 0 found the same: the session has no bias to allow for"
# Then only cam1 and cam2 agree: a minority of the five, refused rather than installed.
grep -q "cannot keep the installed rig frame: only 2 of 5 cameras agree" "$WORK/service0.txt" ||
  fail "--size-bias-bound 0: not refused as a minority: $(tail -3 "$WORK/service0.txt")"
expect_fail "--size-bias-bound must be in [0, 0.1)" install "$SERVICE" --size-bias-bound -1
echo "ok: the service's session: cam0 found moved, cam1-cam4 unchanged (with --size-bias-bound 0: $(grep -cE "^cam[0-4] moved" "$WORK/service0.txt") moved)"
# A pan about the point a camera looks at hardly moves that point: only the turn shows it, against
# the camera's turn tolerance from its pose covariance (core/geometry/pose_information.h; 0.19-0.28
# deg across on this session, 1.3-2.2 deg by the lever rule before). The installed cam2 panned 0.3
# deg, cam4 (the loosest, in the direction its own error hides most) 0.35 deg: each found moved
# beside cam0, the other three kept.
for pan in "2 0.3" "4 0.35"; do
  read -r cam deg <<<"$pan"
  python3 "$SRC/tests/cli/pan_camera.py" "$WORK/p/gt/calibration.yaml" "$WORK/etc3/calibration.yaml" "$cam" "$deg" >/dev/null
  "$MCTRACK" recalibrate "$SERVICE" --install --config "$WORK/etc3/mctrackd.yaml" "${REC[@]}" --no-reload \
    >"$WORK/pan.txt" 2>&1 || fail "cam$cam panned: $(tail -3 "$WORK/pan.txt")"
  grep -q "aligned on 3 of 5: unique" "$WORK/pan.txt" && grep -qE "^cam$cam moved" "$WORK/pan.txt" &&
    [ "$(grep -cE "^cam[0-4] moved" "$WORK/pan.txt")" = 2 ] ||
    fail "cam$cam panned $deg deg: $(sed -n '/^cameras against/,/^object/p' "$WORK/pan.txt")"
  echo "ok: cam$cam panned $deg deg about the point it looks at: $(grep -E "^  cam$cam +moved" "$WORK/pan.txt" | sed "s/; what it looks at/:/")"
done
"$MCTRACK" recalibrate --help | grep -- "--accept-failed" >/dev/null || fail "--help lacks --accept-failed"
"$MCTRACK" rollback --help | grep "a second rollback undoes" >/dev/null || fail "rollback --help"

# kill -9 during --install: first after each step (the test hook pauses there), then at random
# moments. Each run starts from v1 installed (no .prev) and would install v12 (b aligned on v1).
reset() { cp "$WORK/v1.yaml" "$CAL"; rm -f "$CAL.prev"; }
reset
install "$WORK/b/detections.jsonl" --no-reload >/dev/null || fail "reference run"
cp "$CAL" "$WORK/v12.yaml"
check_state() {  # $1 = what was killed
  if cmp -s "$CAL" "$WORK/v1.yaml"; then now=old; elif cmp -s "$CAL" "$WORK/v12.yaml"; then now=new
  else fail "$1: $CAL is neither the old nor the new file"; fi
  [ ! -e "$CAL.prev" ] || cmp -s "$CAL.prev" "$WORK/v1.yaml" || fail "$1: .prev is not the old file"
  [ "$now" = old ] || [ -e "$CAL.prev" ] || fail "$1: new file installed without its .prev"
  counts[$now]=$(( ${counts[$now]:-0} + 1 ))
  temps=$(( temps + $(find "$ETC" -name '.calibration.yaml.install-*' | wc -l) ))
}
declare -A counts
temps=0
steps=("previous written" "previous kept" "new written" "new renamed" "directory synced")
for step in "${steps[@]}"; do
  reset
  MCTRACK_TEST_INSTALL_PAUSE_S=0.3 "${INSTALL_B[@]}" >/dev/null 2>"$WORK/k.err" &
  pid=$!
  for ((i = 0; i < 300; i++)); do grep -q "install step: $step" "$WORK/k.err" && break; sleep 0.05; done
  grep -q "install step: $step" "$WORK/k.err" || fail "never reached step '$step': $(tail -2 "$WORK/k.err")"
  kill -9 $pid; wait $pid 2>/dev/null || true
  check_state "kill after '$step'"
  echo "kill after '$step': $now file ($(grep -c 'install step' "$WORK/k.err") steps logged)"
done
[ "${counts[old]}" -eq 3 ] && [ "${counts[new]}" -eq 2 ] || fail "step kills: old ${counts[old]}, new ${counts[new]}"
# Random moments: the hook pauses 20 ms per step (the install takes ~0.1 s of a ~0.5 s run), the kill lands anywhere in 0.15..0.54 s.
for ((r = 0; r < 10; r++)); do
  reset
  MCTRACK_TEST_INSTALL_PAUSE_S=0.02 "${INSTALL_B[@]}" >/dev/null 2>&1 &
  pid=$!
  sleep "0.$((RANDOM % 40 + 15))"
  kill -9 $pid 2>/dev/null || true; wait $pid 2>/dev/null || true
  check_state "random kill $r"
done
install "$WORK/b/detections.jsonl" --no-reload >/dev/null || fail "install after the kills"
[ -z "$(find "$ETC" -name '.calibration.yaml.install-*')" ] || fail "temp files left after a clean install"
# install-healed: a heal of cam1 (5 mm along x, 0.5 deg about z) on the installed calibration.
cp "$CAL" "$WORK/pre_heal.yaml"
heal() {  # heal OUT FROM_ID [drop]: the installed file with cam1 healed and FROM_ID's header
  python3 - "$CAL" "$1" "$2" "${3:-}" <<'PY'
import math, re, sys
src, out, from_id, drop = sys.argv[1:]
text, cam, lines = open(src).read(), None, []
for line in text.splitlines():
    m = re.match(r"^(\s*)- id: (\S+)", line)
    if m:
        cam = m.group(2)
    if drop and cam == drop and not line.startswith("objects"):
        continue
    if cam == "cam1" and "rig_from_camera:" in line:
        q = [float(v) for v in re.search(r"q: \[([^\]]*)\]", line).group(1).split(",")]
        t = [float(v) for v in re.search(r"t: \[([^\]]*)\]", line).group(1).split(",")]
        h = math.radians(0.5) / 2  # q * (cos h, 0, 0, sin h)
        w, x, y, z = q
        q = [w * math.cos(h) - z * math.sin(h), x * math.cos(h) + y * math.sin(h),
             y * math.cos(h) - x * math.sin(h), z * math.cos(h) + w * math.sin(h)]
        t[0] += 0.005
        line = re.sub(r"q: \[[^\]]*\]", "q: [%s]" % ", ".join("%.12f" % v for v in q), line)
        line = re.sub(r"t: \[[^\]]*\]", "t: [%s]" % ", ".join("%.9f" % v for v in t), line)
    if cam and drop and line.startswith("objects"):
        cam = None
    lines.append(line)
head = "# Healed by mctrackd (tracker.auto_heal) from %s\n" % src
if from_id:
    head += "# healed_from_calibration: %s\n" % from_id
head += "# Heals:\n#   2026-12-24T00:00:00Z cam1 moved 5.00 mm, 0.500 deg; (test)\n"
open(out, "w").write(head + "\n".join(lines) + "\n")
PY
}
installed_id=$("$MCTRACK" install-healed --config "$ETC/mctrackd.yaml" --healed "$WORK/pre_heal.yaml" --no-reload |
  sed -n 's/.* is already installed (calibration \([0-9a-f]*\)).*/\1/p')
[ -n "$installed_id" ] || fail "install-healed of the installed file itself: not 'already installed'"
HEALED=$ETC/calibration.healed.yaml
heal "$HEALED" ""
expect_fail "no '# healed_from_calibration: ' line" "$MCTRACK" install-healed --config "$ETC/mctrackd.yaml" --no-reload
heal "$HEALED" 0123456789abcdef
expect_fail "was healed from calibration 0123456789abcdef, but $CAL is calibration $installed_id now" \
  "$MCTRACK" install-healed --config "$ETC/mctrackd.yaml" --no-reload
heal "$HEALED" "$installed_id" cam2
expect_fail "not installed: $HEALED: it has 2 cameras, the installed one 3" \
  "$MCTRACK" install-healed --config "$ETC/mctrackd.yaml" --no-reload
cmp -s "$CAL" "$WORK/pre_heal.yaml" || fail "a refused install-healed changed the installed file"
heal "$HEALED" "$installed_id"
"$MCTRACK" install-healed --config "$ETC/mctrackd.yaml" --no-reload >"$WORK/healed.txt" 2>&1 ||
  fail "install-healed: $(cat "$WORK/healed.txt")"
cat "$WORK/healed.txt"
grep -q "^heal: 2026-12-24T00:00:00Z cam1 moved 5.00 mm" "$WORK/healed.txt" || fail "install-healed: the record"
grep -qx "cam1 moved 5.0 mm, 0.50 deg (healed)" "$WORK/healed.txt" || fail "install-healed: cam1's change"
[ "$(grep -c "(healed)$" "$WORK/healed.txt")" = 1 ] || fail "install-healed: another camera changed"
grep -q "^installed $CAL (calibration [0-9a-f]*, healed from $installed_id, the installed rig frame); previous kept as $CAL.prev$" \
  "$WORK/healed.txt" || fail "install-healed: the install line"
cmp -s "$CAL" "$HEALED" && cmp -s "$CAL.prev" "$WORK/pre_heal.yaml" || fail "install-healed: files"
"$MCTRACK" rollback --config "$ETC/mctrackd.yaml" --no-reload >/dev/null || fail "rollback after install-healed"
cmp -s "$CAL" "$WORK/pre_heal.yaml" || fail "rollback did not restore the pre-heal calibration"
echo "ok: install-healed: the change said, installed, rolled back; no header, stale, a camera missing refused"

# --frame-on-poses: the frame kept on the object's poses (240 frame sets posed by the unmoved
# installed cam1 and cam2); how far that is from the cameras' alignment is printed. Its accuracy
# is daemon_bump's (MCT_BUMP_E2E=1): the old frame's truth through cam1 above is the cameras'.
cp "$WORK/v1.yaml" "$CAL"
install "$WORK/b/detections.jsonl" --no-reload --frame-on-poses >"$WORK/poses.txt" || fail "--frame-on-poses: $(tail -3 "$WORK/poses.txt")"
grep -E "^world frame kept on the object's poses: 240 frame sets posed by the unmoved installed cameras" "$WORK/poses.txt" ||
  fail "--frame-on-poses: $(grep -i "world frame" "$WORK/poses.txt")"
grep -qE "^cam0 moved (9|10)\.[0-9] mm, (0\.9|1\.0)[0-9] deg$" "$WORK/poses.txt" || fail "--frame-on-poses: cam0 not reported moved"
expect_fail "--new-frame and --frame-on-poses exclude each other" install "$WORK/b/detections.jsonl" --no-reload --frame-on-poses --new-frame
# A camera's response carried over (docs/maintenance.md, "Carried over by --install"): the
# installed cam2 has response gamma 2.2 (an earlier recalibration's); b's detections header
# states none, so the new calibration (installed, and in --out) keeps 2.2 for cam2 and says that
# b's corners were made linear; cam0 and cam1 stay linear. A header that states cam2's own
# response wins. Without --install nothing is carried over.
cp "$WORK/v1.yaml" "$CAL"; rm -f "$CAL.prev"
python3 - "$CAL" <<'PY'
import re, sys
out, cam = [], None
for line in open(sys.argv[1]).read().splitlines():
    m = re.match(r'^  - id: "?([^"]*)"?$', line)
    cam = m.group(1) if m else cam
    out.append(line)
    if cam == "cam2" and line.startswith("    rig_from_camera:"):
        out.append("    response_gamma: 2.2")
open(sys.argv[1], "w").write("\n".join(out) + "\n")
PY
grep -q "response_gamma: 2.2" "$CAL" || fail "the installed cam2 has no response"
install "$WORK/b/detections.jsonl" --no-reload --out "$WORK/resp" >"$WORK/resp.txt" || fail "response kept: $(tail -3 "$WORK/resp.txt")"
grep -x "cam2: response gamma 2.2 kept from the installed calibration, but its corners in $WORK/b/detections.jsonl were made linear (the header states no response): for corners made with it, \`mctrack detect --response-gamma 2.2\`, then recalibrate that file" "$WORK/resp.txt" ||
  fail "no kept line for cam2: $(grep -i response "$WORK/resp.txt")"
[ "$(grep -c "response gamma" "$WORK/resp.txt")" = 1 ] || fail "a kept line for another camera"
responses() { python3 -c 'import sys, yaml; print(" ".join("%s=%s" % (c["id"], c.get("response_gamma", 1)) for c in yaml.safe_load(open(sys.argv[1]))["cameras"]))' "$1"; }
[ "$(responses "$CAL")" = "cam0=1 cam1=1 cam2=2.2" ] || fail "installed responses: $(responses "$CAL")"
[ "$(responses "$WORK/resp/calibration.yaml")" = "cam0=1 cam1=1 cam2=2.2" ] || fail "--out responses: $(responses "$WORK/resp/calibration.yaml")"
python3 - "$WORK/b/detections.jsonl" "$WORK/b15.jsonl" <<'PY'
import json, sys
lines = open(sys.argv[1]).read().split("\n")
h = json.loads(lines[0]); h["cameras"][2]["response_gamma"] = 1.5; lines[0] = json.dumps(h)
open(sys.argv[2], "w").write("\n".join(lines))
PY
install "$WORK/b15.jsonl" --no-reload >"$WORK/resp15.txt" || fail "stated response: $(tail -3 "$WORK/resp15.txt")"
! grep -q "kept from the installed" "$WORK/resp15.txt" || fail "a stated response was overridden"
[ "$(responses "$CAL")" = "cam0=1 cam1=1 cam2=1.5" ] || fail "stated response not installed: $(responses "$CAL")"
"$MCTRACK" recalibrate "$WORK/b/detections.jsonl" --config "$ETC/mctrackd.yaml" "${REC[@]}" --out "$WORK/resp_out" >"$WORK/resp_out.txt" ||
  fail "--out only: $(tail -3 "$WORK/resp_out.txt")"
! grep -q "kept from the installed" "$WORK/resp_out.txt" && [ "$(responses "$WORK/resp_out/calibration.yaml")" = "cam0=1 cam1=1 cam2=1" ] ||
  fail "--out without --install carried a response over"
echo "ok: the installed cam2's response kept over a header stating none (said), a stated one wins"

# Beside a running service (its control socket answers: a stub that accepts and closes, at the
# config's control.socket): recalibrate says so and every thread it runs is at nice 10 (read from
# /proc while it runs, --geometry-threads 2 --threads 2: worker threads exist); none of the runs
# above (no socket) said it.
! grep -q "^mctrackd is running (" "$WORK/first.txt" "$WORK/second.txt" "$WORK/resp.txt" || fail "yielded without a service"
SOCK=$WORK/ctl.sock
python3 - "$SOCK" <<'PY' &
import socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM); s.bind(sys.argv[1]); s.listen(8)
while True:
    c, _ = s.accept(); c.close()
PY
stub=$!
for ((i = 0; i < 100; i++)); do [ -S "$SOCK" ] && break; sleep 0.05; done
cp "$ETC/mctrackd.yaml" "$WORK/ctl.yaml"
sed -i "s|^calibration: calibration.yaml|calibration: $CAL|" "$WORK/ctl.yaml"
printf 'control: {socket: %s}\n' "$SOCK" >>"$WORK/ctl.yaml"
"$MCTRACK" recalibrate "$SERVICE" --config "$WORK/ctl.yaml" --no-held-out --threads 2 --geometry-threads 2 \
  --out "$WORK/yield" >"$WORK/yield.txt" 2>&1 &
pid=$!
declare -A nices
threads=0
while kill -0 $pid 2>/dev/null; do
  # From the line on (flushed before the work): every thread is the recalibration's.
  grep -q "^mctrackd is running (" "$WORK/yield.txt" || { sleep 0.01; continue; }
  n=0
  for st in /proc/$pid/task/*/stat; do
    v=$(sed 's/.*) //' "$st" 2>/dev/null | awk '{print $17}') || continue
    [ -n "$v" ] || continue
    nices[$v]=1; n=$((n + 1))
  done
  [ $n -gt $threads ] && threads=$n
  sleep 0.02
done
wait $pid || fail "recalibrate beside the stub: $(tail -3 "$WORK/yield.txt")"
kill $stub; wait $stub 2>/dev/null || true
grep -qx "mctrackd is running ($SOCK answers): recalibrating at nice 10 so that its threads come first (--geometry-threads N uses at most N cores)" "$WORK/yield.txt" ||
  fail "no yield line: $(head -3 "$WORK/yield.txt")"
[ "$threads" -ge 2 ] || fail "no worker thread seen while it ran (at most $threads threads)"
[ "${!nices[*]}" = 10 ] || fail "thread nice values seen: ${!nices[*]} (want only 10)"
echo "ok: beside the service's socket: the line said, up to $threads threads seen, all at nice 10"
echo "ok: 15 kills: old file ${counts[old]}, new file ${counts[new]} times, never anything else; $temps temp files seen after kills, removed by the next install"
echo PASS
