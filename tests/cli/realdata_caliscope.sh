# Real recording caliscope-4cam (4 fixed webcams, hand-held inverted ChArUco board): import ->
# recalibrate -> cross-camera transfer error of our calibration vs the recording's own (caliscope)
# calibration, on the same detections and the same corners (board markers 0-9).
source "$(dirname "$0")/lib.bash"
DATA="$SRC/../shared/data/caliscope-4cam"
[ -d "$DATA" ] || fail "missing recording $DATA"
"$MCTRACK" import caliscope "$DATA" --out "$WORK/cs" 2>"$WORK/import.log"
for k in 0 1 2 3; do
  [ -f "$WORK/cs/$k/calib.xml" ] || fail "no calib.xml for camera $k"
  [ "$(ls "$WORK/cs/$k" | grep -c '\.png$')" -eq 111 ] || fail "camera $k: not 111 frames"
done
[ -f "$WORK/cs/26.png" ] && fail "frames must be in camera folders"
[ -f "$WORK/cs/0/26.png" ] && [ -f "$WORK/cs/3/136.png" ] || fail "frames not named by sync_index"
[ "$(head -1 "$WORK/cs/timestamps.csv")" = "frame,t_ns" ] || fail "timestamps.csv header"
[ "$(wc -l < "$WORK/cs/timestamps.csv")" -eq 112 ] || fail "timestamps.csv rows"
DET=(--dictionary DICT_4X4_1000 --marker-size 0.0405 --inverted)

# The detections as a file (the defaults: the model fit with the PSF's shape and elongation), for the transfer
# error, and the plain recalibration from it (intrinsics kept from camera_array.toml). Straight
# from the folder it is the same calibration (cli.e2e_paper, cli.detect_model_fit); detecting these
# 1700 markers once keeps this test's CI time down.
"$MCTRACK" detect "$WORK/cs" "${DET[@]}" --out "$WORK/det.jsonl" 2>/dev/null
"$MCTRACK" recalibrate "$WORK/det.jsonl" --out "$WORK/plain" > "$WORK/plain.txt"
# With intrinsics refined and a tighter robust loss (the webcams are not exactly synchronous).
"$MCTRACK" recalibrate "$WORK/det.jsonl" --refine-intrinsics --huber 1 --out "$WORK/refined" > /dev/null

T=(--markers 0-9 --json)
# --markers takes the id-list syntax of `mctrack markers`: a huge range or a repeated id is
# refused at once (a range was once expanded id by id, however long).
for bad in 0-2000000000 0-9,5 9-0 x; do
  expect_fail "--markers: ids '$bad'" timeout 20 "$MCTRACK" transfer-error \
    "$WORK/cs/caliscope_calibration.yaml" "$WORK/det.jsonl" --markers "$bad"
done
"$MCTRACK" transfer-error "$WORK/cs/caliscope_calibration.yaml" "$WORK/det.jsonl" "${T[@]}" > "$WORK/t_ref.json"
"$MCTRACK" transfer-error "$WORK/plain/calibration.yaml" "$WORK/det.jsonl" "${T[@]}" > "$WORK/t_plain.json"
"$MCTRACK" transfer-error "$WORK/refined/calibration.yaml" "$WORK/det.jsonl" "${T[@]}" > "$WORK/t_refined.json"
python3 - "$WORK" <<'PY'
import json, sys
w = sys.argv[1]
ref, plain, refined = (json.load(open(f"{w}/t_{n}.json")) for n in ("ref", "plain", "refined"))
for name, j in (("caliscope", ref), ("ours plain", plain), ("ours refined", refined)):
    print(f"{name:13s} median {j['median_px']:.3f} p90 {j['p90_px']:.3f} mean {j['mean_px']:.3f} "
          f"corners {j['corners']} source fit {j['source_fit']['median_px']:.3f}")
ok = True
def check(cond, what):
    global ok
    print(("ok: " if cond else "FAIL: ") + what)
    ok &= bool(cond)
# Same corners for all three: the layouts hold markers 0-9 and every camera is calibrated.
check(ref["corners"] == plain["corners"] == refined["corners"] > 15000, "same corners evaluated")
# (Edge-line corners: 0.24 px; the model fit's: 0.15, docs/benchmarks.md.)
check(0.1 < ref["source_fit"]["median_px"] < 0.5, "the known board layout fits single cameras")
check(1.5 < ref["median_px"] < 3.5, "caliscope's own calibration is in its expected range")
check(plain["median_px"] < ref["median_px"], "plain recalibration beats caliscope (median)")
check(refined["median_px"] < ref["median_px"] and refined["median_px"] < 1.9,
      "refined recalibration beats caliscope and the README's ~1.9 px (median)")
check(refined["p90_px"] < ref["p90_px"] and refined["mean_px"] < ref["mean_px"],
      "refined recalibration beats caliscope (p90, mean)")
sys.exit(0 if ok else 1)
PY
check_json "$WORK/plain/summary.json" 'j["frames_posed"] >= 100' "frames posed"
echo PASS
