# mctrack record, standalone on the sim backend (low resolution, a few seconds each): a session
# in layout A that `mctrack recalibrate` reads (folder and detections.jsonl), an existing session
# refused, a lost camera and a full disk (a 2 MB tmpfs in a private mount namespace, root only)
# stop cleanly with the reason and exit 1 leaving a session valid up to its last complete frame
# set, and --until-covered stops by itself once the coverage is met.
source "$(dirname "$0")/lib.bash"
"$MCTRACK" simulate --preset rig3 --seed 1 --frames 5 --no-images --corners exact --out "$WORK/s" >/dev/null 2>&1
"$MCTRACK" simulate --preset box --seed 1 --frames 5 --no-images --corners exact --out "$WORK/b" >/dev/null 2>&1
config() {  # config PRESET SIMDIR FPS PRELOAD CAMERAS...
  local preset=$1 dir=$2 fps=$3 preload=$4; shift 4
  echo "calibration: $dir/gt/calibration.yaml"
  echo "cameras:"
  for c in "$@"; do
    echo "  - {id: $c, backend: sim, params: {preset: $preset, fps: $fps, preload_frames: $preload, seed: 1}}"
  done
}
config rig3 "$WORK/s" 10 16 cam0 cam1 cam2 > "$WORK/rig3.yaml"
config box "$WORK/b" 5 24 cam0 cam1 cam2 cam3 cam4 > "$WORK/box.yaml"

# check_session DIR CAMERAS MIN_SETS [partial]: every frame of timestamps.csv has a whole PNG
# (IEND) per camera, a frames.csv row per camera and a detections line (the sets whose live
# detection fell behind are detected after the stop; `partial`, a session ended by a full disk:
# at least half); nothing else; no staging left.
check_session() {
  python3 - "$1" "$2" "$3" "${4:-all}" <<'PY'
import csv, json, os, sys
d, ncam, min_sets, mode = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
rows = list(csv.reader(open(os.path.join(d, "timestamps.csv"))))
assert rows[0] == ["frame", "t_ns"], rows[0]
frames = [int(r[0]) for r in rows[1:]]
assert len(frames) >= min_sets, f"{len(frames)} frame sets < {min_sets}"
for k in range(ncam):
    pngs = sorted(int(f[:-4]) for f in os.listdir(os.path.join(d, str(k))) if f.endswith(".png"))
    assert pngs == frames, f"camera folder {k}: {pngs} != timestamps {frames}"
    assert os.path.isfile(os.path.join(d, str(k), "calib.xml"))
    for n in frames:
        with open(os.path.join(d, str(k), f"{n}.png"), "rb") as fh:
            assert fh.read()[-8:-4] == b"IEND", f"{k}/{n}.png is not whole"
fr = list(csv.DictReader(open(os.path.join(d, "frames.csv"))))
assert len(fr) == ncam * len(frames), f"frames.csv: {len(fr)} rows for {len(frames)} sets"
assert sorted({int(r["frame"]) for r in fr}) == frames
# Sets whose live detection was skipped (behind) have no detections line: a subset, in order.
det = open(os.path.join(d, "detections.jsonl")).read().splitlines()
det_frames = [json.loads(l)["frame"] for l in det[1:]]
assert det_frames == [f for f in frames if f in set(det_frames)], "detections.jsonl: not in order"
assert set(det_frames) <= set(frames), f"detections.jsonl: frames not recorded"
need = len(frames) if mode == "all" else len(frames) // 2
assert len(det_frames) >= need, f"detections.jsonl: {len(det_frames)} of {len(frames)}"
cams = open(os.path.join(d, "cameras.yaml")).read()
assert all(f'{{folder: {k}, id: "cam{k}"}}' in cams for k in range(ncam)), cams
for f in ("mctrackd.yaml", "calibration.yaml"):
    assert os.path.isfile(os.path.join(d, f)), f
left = [f for f in os.listdir(os.path.dirname(os.path.abspath(d))) if ".partial" in f]
assert not left, f"staging left: {left}"
print(f"ok: {d}: {len(frames)} whole frame sets x {ncam} cameras")
PY
}

# --- A recording, recalibrated from its folder and from its detections.
out=$("$MCTRACK" record --config "$WORK/rig3.yaml" --out "$WORK/sess" --duration 2 2>"$WORK/err")
echo "$out"
in_text "$out" -q "^stopped: --duration reached" || fail "no clean stop: $out"
grep -q "^record: .* sets | cam0 " "$WORK/err" || fail "no progress lines: $(cat "$WORK/err")"
grep -q "missing: " "$WORK/err" || fail "no advice in the progress: $(cat "$WORK/err")"
check_session "$WORK/sess" 3 10
for input in "$WORK/sess" "$WORK/sess/detections.jsonl"; do
  rc=0
  "$MCTRACK" recalibrate "$input" --dictionary DICT_4X4_50 --marker-size 0.04 \
    --out "$WORK/cal" --overwrite >"$WORK/recal" 2>&1 || rc=$?
  [ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "recalibrate $input: exit $rc: $(tail -3 "$WORK/recal")"
  [ -s "$WORK/cal/calibration.yaml" ] || fail "recalibrate $input wrote no calibration"
  "$MCTRACK" report "$WORK/cal" --truth "$WORK/s/gt" | grep -i "camera" | head -3
  echo "ok: recalibrate $input (exit $rc)"
done

# --- On a terminal (script(1) gives it one, 80 columns): two lines redrawn in place, cut to the
# width, the advice on its own line.
if command -v script >/dev/null; then
  MCT_CMD="stty cols 80; '$MCTRACK' record --config '$WORK/rig3.yaml' --out '$WORK/tty' --duration 1.5 >/dev/null"
  script -qc "$MCT_CMD" /dev/null > "$WORK/tty.txt" 2>&1 || fail "record on a tty failed: $(cat -v "$WORK/tty.txt")"
  python3 - "$WORK/tty.txt" <<'PY' || fail "tty progress: $(cat -v "$WORK/tty.txt" | head -c 600)"
import sys
t = open(sys.argv[1], "rb").read().decode()
assert "\x1b[1A" in t, "not redrawn in place"
lines = [l for l in t.replace("\x1b[1A", "\n").replace("\r", "\n").split("\n") if l.strip("\x1b[K ")]
assert any(l.replace("\x1b[K", "").startswith("missing: ") for l in lines), "no advice line"
assert max(len(l.replace("\x1b[K", "")) for l in lines) <= 79, "a line is wider than the terminal"
print("ok: tty progress, two lines in place, <= 79 columns")
PY
fi

# --- Bad input: one line, nothing created.
expect_fail "--duration must be >= 0" "$MCTRACK" record --config "$WORK/rig3.yaml" --out "$WORK/x" --duration -1
expect_fail "--marker-size must be > 0" "$MCTRACK" record --config "$WORK/rig3.yaml" --out "$WORK/x" --marker-size 0
expect_fail "queue_sets must be >= 1" "$MCTRACK" record --config "$WORK/rig3.yaml" --out "$WORK/x" --queue-sets 0
expect_fail "missing.yaml" "$MCTRACK" record --config "$WORK/missing.yaml" --out "$WORK/x"
sed 's/id: cam2/id: cam7/' "$WORK/rig3.yaml" > "$WORK/bad.yaml"
expect_fail "cam7" "$MCTRACK" record --config "$WORK/bad.yaml" --out "$WORK/x"
[ ! -e "$WORK/x" ] || fail "a refused record created its output"
[ -z "$(ls -A "$WORK" | grep partial || true)" ] || fail "a refused record left a staging folder"

# --- An existing session is refused before any camera opens.
expect_fail "already exists" "$MCTRACK" record --config "$WORK/rig3.yaml" --out "$WORK/sess" --duration 1
check_session "$WORK/sess" 3 10

# --- Ctrl-C (SIGINT) ends a recording normally: exit 0, the session committed.
"$MCTRACK" record --config "$WORK/rig3.yaml" --out "$WORK/int" --duration 60 >"$WORK/int.out" 2>/dev/null &
pid=$!
for _ in $(seq 1 100); do [ -n "$(ls "$WORK"/.int.partial-*/0/ 2>/dev/null | grep png)" ] && break; sleep 0.1; done
sleep 0.5
kill -INT $pid
rc=0; wait $pid || rc=$?
[ $rc -eq 0 ] || fail "SIGINT: exit $rc"
grep -q "^stopped: interrupted (SIGINT)" "$WORK/int.out" || fail "SIGINT: $(cat "$WORK/int.out")"
check_session "$WORK/int" 3 1

# --- A camera lost: the reason, exit 1, the frame sets before it kept.
rc=0
MCTRACKD_TEST_SIM_STOP_CAMERA=1:15 "$MCTRACK" record --config "$WORK/rig3.yaml" --out "$WORK/lost" \
  --duration 30 >/dev/null 2>"$WORK/err" || rc=$?
[ $rc -eq 1 ] || fail "camera lost: exit $rc"
tail -n 1 "$WORK/err" | grep -E "^mctrack record: error: stopped: camera cam1 lost: .*holds the [0-9]+ complete" ||
  fail "camera lost: $(tail -n 1 "$WORK/err")"
check_session "$WORK/lost" 3 5

# --- A full disk: with the free-space margin (stops before the set that would not fit) and
# without it (a PNG write fails: that set is removed again).
if [ "$(id -u)" = 0 ]; then
  mkdir -p "$WORK/small"
  export MCTRACK WORK
  unshare -m bash -euo pipefail -c '
    mount -t tmpfs -o size=2m tmpfs "$WORK/small"
    for margin in 2 0; do
      rc=0
      "$MCTRACK" record --config "$WORK/rig3.yaml" --out "$WORK/small/s$margin" --duration 30 \
        --free-space-margin $margin >/dev/null 2>"$WORK/err$margin" || rc=$?
      echo "margin $margin: exit $rc: $(tail -n 1 "$WORK/err$margin")"
      [ $rc -eq 1 ] || exit 1
      tail -n 1 "$WORK/err$margin" | grep -qE "^mctrack record: error: stopped: disk full" || exit 1
      cp -r "$WORK/small/s$margin" "$WORK/full$margin"
      rm -rf "$WORK/small/s$margin"
    done
  ' || fail "disk full: $(tail -n 1 "$WORK"/err* 2>/dev/null)"
  check_session "$WORK/full2" 3 1 partial
  check_session "$WORK/full0" 3 1 partial
  "$MCTRACK" detect "$WORK/full0" --dictionary DICT_4X4_50 --marker-size 0.04 --out "$WORK/d.jsonl" 2>/dev/null
else
  echo "SKIP: disk full (needs root for unshare -m + mount)"
fi

# --- A replay as fast as possible drops nothing (the writer's queue waits instead): every
# recorded frame set of the source comes out, with the same detections.
"$MCTRACK" simulate --preset rig3 --seed 3 --frames 12 --out "$WORK/sim12" >/dev/null 2>&1
{
  echo "calibration: $WORK/sim12/gt/calibration.yaml"
  echo "cameras:"
  for c in cam0 cam1 cam2; do
    echo "  - {id: $c, backend: replay, params: {path: $WORK/sim12/images, fps: 30, realtime: false}}"
  done
} > "$WORK/replay.yaml"
out=$("$MCTRACK" record --config "$WORK/replay.yaml" --out "$WORK/rp" --queue-sets 1 2>/dev/null)
printf '%s
' "$out" | grep -q "^stopped: the replayed recording ended" || fail "replay: $out"
check_session "$WORK/rp" 3 12
[ "$(($(wc -l < "$WORK/rp/timestamps.csv") - 1))" -eq 12 ] || fail "replay: not 12 frame sets"
# Lossless: every recorded PNG is the source's, byte for byte (which implies what detecting both
# once checked, identical detections, at none of its cost).
for k in 0 1 2; do
  for n in $(seq 0 11); do
    cmp -s "$WORK/sim12/images/$k/$n.png" "$WORK/rp/$k/$n.png" ||
      fail "replay: the recorded image $k/$n.png differs from the source's"
  done
done
echo "ok: replay: 12 frame sets, every image identical to the source's (lossless)"

# --- --until-covered: stops by itself (the box rig, 5 cameras, a low pair threshold).
out=$("$MCTRACK" record --config "$WORK/box.yaml" --out "$WORK/cov" --duration 60 --until-covered \
  --min-pair-observations 10 2>/dev/null)
printf '%s\n' "$out" | tail -n 2
in_text "$out" -q "^stopped: covered" || fail "--until-covered did not stop: $out"
printf '%s\n' "$out" | head -n 1 | grep -q "| covered$" || fail "not covered: $out"
check_session "$WORK/cov" 5 1
echo PASS
