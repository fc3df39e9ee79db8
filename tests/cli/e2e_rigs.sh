# The 3-camera rig, the fisheye rig and the box, end to end from rendered images: simulate renders
# each frame and detects on it (the same corners `mctrack detect` finds on the written PNGs, which
# are lossless); --no-images only skips writing the PNGs, which nothing here reads (a third of
# simulate's time). cli.e2e_paper covers detect on written images.
source "$(dirname "$0")/lib.bash"
for preset in rig3 fisheye box; do
  "$MCTRACK" simulate --preset $preset --frames 150 --seed 5 --no-images --out "$WORK/$preset" >/dev/null
  "$MCTRACK" recalibrate "$WORK/$preset/detections.jsonl" --out "$WORK/$preset/cal" >/dev/null
  "$MCTRACK" report "$WORK/$preset/cal" --truth "$WORK/$preset/gt" --json > "$WORK/$preset/acc.json"
  check_json "$WORK/$preset/acc.json" 'j["camera_translation_mm"] < 2.0 and j["configuration_mm"] < 0.4' "$preset rig"
  check_json "$WORK/$preset/acc.json" 'j["object_translation_mm"] < 0.6 and j["object_rotation_deg"] < 0.3 and j["object_rotation_max_deg"] < 2.0' "$preset object"
done
echo PASS
