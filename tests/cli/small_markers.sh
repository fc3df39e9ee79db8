# Issue 9, item 4 from rendered images and our own detector's detections: the paper prism
# scaled by 0.5 (2 cm markers, 8-14 px) at 0.9 m, 150 frame sets rendered with blur sigma
# 0.5 px, `mctrack detect` at its defaults (offline since session 20: the rescue of undecoded
# candidates and the whole-marker model fit with the PSF's shape), `recalibrate` without
# --objects, `report --truth`. Asserted, the item's bounds: one object of all 8 markers (a few
# steep views of 8-11 px markers once made pairs of adjacent faces look loose, and the automatic
# grouping split the prism into 3 objects), <= 5 % of the frame sets with a detection dropped,
# and counted so in the certificate, every posed frame set within 1 deg, cameras <= 2 mm,
# configuration <= 0.4 mm. Measured 2026-12-25: 1581 detections, 150/150 posed, worst 0.16 deg,
# cameras 0.14 mm, configuration 0.023 mm (with the edge lines and no rescue: ~6 markers per
# frame set, 4 of 149 frame sets 1.2-3.2 deg off, cameras 2.5 mm).
source "$(dirname "$0")/lib.bash"
"$MCTRACK" simulate --preset paper-r0.9 --frames 1 --no-images --out "$WORK/base" >/dev/null
python3 "$SRC/bench/small_markers_eval.py" scene "$WORK/base/scene.yaml" "$WORK/scene.yaml" \
  --scale 0.5 --blur 0.5 --noise 2 --gamma 1
"$MCTRACK" simulate --scene "$WORK/scene.yaml" --frames 150 --threads 2 --out "$WORK/s" \
  >/dev/null 2>&1
"$MCTRACK" detect "$WORK/s/images" --dictionary DICT_4X4_50 --marker-size 0.02 --threads 2 \
  --out "$WORK/d.jsonl" 2>/dev/null
rc=0
"$MCTRACK" recalibrate "$WORK/d.jsonl" --out "$WORK/r" > "$WORK/r.txt" 2>&1 || rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "recalibrate exit $rc: $(tail -n 3 "$WORK/r.txt")"
"$MCTRACK" report "$WORK/r" --truth "$WORK/s/gt" --json > "$WORK/acc.json"
python3 "$SRC/bench/small_markers_eval.py" eval --name blur0.5/default --exit $rc \
  --detections "$WORK/d.jsonl" --summary "$WORK/r/summary.json" --accuracy "$WORK/acc.json" \
  --out "$WORK/e.json"
check_json "$WORK/e.json" '"objects" not in j and "error" not in j' "one object"
python3 - "$WORK/r/calibration.yaml" <<'PY' || fail "the object is not all 8 markers"
import sys, yaml
c = yaml.safe_load(open(sys.argv[1]))
ids = sorted(m["id"] for m in c["objects"][0]["markers"])
print("object markers", ids)
sys.exit(len(c["objects"]) != 1 or ids != list(range(8)))
PY
check_json "$WORK/e.json" 'j["frames_with_detections"] >= 140 and j["frames_dropped"] <= 0.05 * j["frames_with_detections"]' "<= 5 % dropped"
check_json "$WORK/e.json" 'j["certificate_dropped"] == j["frames_dropped"]' "dropped counted"
check_json "$WORK/e.json" 'j["frames_over_1deg"] == 0' "every posed frame set within 1 deg"
check_json "$WORK/e.json" 'j["camera_mm"] <= 2.0' "cameras <= 2 mm"
check_json "$WORK/e.json" 'j["configuration_mm"] <= 0.4' "configuration <= 0.4 mm"
echo PASS
