# Paper replica (5 cameras, 0.9 m): render -> detect -> recalibrate from the images -> compare
# with ground truth. Bounds a little looser than the goals in docs/benchmarks.md.
source "$(dirname "$0")/lib.bash"
"$MCTRACK" simulate --preset paper-r0.9 --frames 150 --seed 3 --out "$WORK/s"
[ -f "$WORK/s/images/0/calib.xml" ] && [ -f "$WORK/s/images/4/0.png" ] || fail "layout A not written"
"$MCTRACK" detect "$WORK/s/images" --dictionary DICT_4X4_50 --marker-size 0.04 --out "$WORK/det.jsonl"
"$MCTRACK" recalibrate "$WORK/det.jsonl" --out "$WORK/cal"
for f in calibration.yaml trajectory.csv summary.json; do [ -f "$WORK/cal/$f" ] || fail "missing $f"; done
"$MCTRACK" report "$WORK/cal" --truth "$WORK/s/gt" --json > "$WORK/acc.json"
check_json "$WORK/acc.json" 'j["cameras"] == 5 and j["camera_translation_mm"] < 1.5' "camera translation"
check_json "$WORK/acc.json" 'j["markers"] == 8 and j["configuration_mm"] < 0.3' "configuration"
check_json "$WORK/acc.json" 'j["scale_error"] < 0.003' "scale"
check_json "$WORK/acc.json" 'j["object_translation_mm"] < 0.45 and j["object_rotation_deg"] < 0.25' "object pose"
check_json "$WORK/acc.json" 'j["object_rotation_max_deg"] < 2.0' "no flipped frame"
check_json "$WORK/cal/summary.json" 'j["frames_posed"] >= 140 and j["final_rms_px"] < 0.5' "summary"
# Recalibrating straight from the image folder gives the same calibration as via detect, byte
# for byte. Shown on the folder's first 30 frame sets (a copy of layout A: each camera's
# calib.xml and its first 30 PNGs, the first 30 rows of timestamps.csv) against detect's lines of
# those sets (det.jsonl's header and first 30 lines: what detect writes for that folder):
# equality needs no more, and detecting the whole folder a third time was a third of this test
# (cli.detect_model_fit checks it again for the model fit's flags).
SUB=$WORK/sub
for k in 0 1 2 3 4; do
  mkdir -p "$SUB/$k"
  ln "$WORK/s/images/$k/calib.xml" "$SUB/$k/"
  for n in $(seq 0 29); do ln "$WORK/s/images/$k/$n.png" "$SUB/$k/"; done
done
head -n 31 "$WORK/s/images/timestamps.csv" > "$SUB/timestamps.csv"
head -n 31 "$WORK/det.jsonl" > "$WORK/sub.jsonl"
"$MCTRACK" recalibrate "$WORK/sub.jsonl" --out "$WORK/subcal" >/dev/null
"$MCTRACK" recalibrate "$SUB" --dictionary DICT_4X4_50 --marker-size 0.04 --out "$WORK/cal2" >/dev/null
cmp "$WORK/subcal/calibration.yaml" "$WORK/cal2/calibration.yaml" || fail "folder and jsonl inputs differ"
echo PASS
