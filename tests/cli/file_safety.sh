# File safety at the command line: every --out (a set folder or one file) is kept unless
# --overwrite, which keeps the previous one as OUT.prev; hostile inputs (FIFO, /dev/zero, a
# directory, a broken calib.xml) give one clear line at once, never a hang or OpenCV's text.
source "$(dirname "$0")/lib.bash"
S=(--preset rig3 --frames 6 --seed 1)
"$MCTRACK" simulate "${S[@]}" --out "$WORK/s" >/dev/null 2>&1
expect_fail "'$WORK/s' already exists" "$MCTRACK" simulate "${S[@]}" --out "$WORK/s"
expect_fail "--overwrite" "$MCTRACK" simulate "${S[@]}" --out "$WORK/s"
"$MCTRACK" simulate --preset rig3 --frames 8 --seed 2 --out "$WORK/s" --overwrite >/dev/null 2>&1
[ "$(ls "$WORK/s/images/0" | grep -c png)" = 8 ] || fail "simulate --overwrite: not the new set"
[ "$(ls "$WORK/s.prev/images/0" | grep -c png)" = 6 ] || fail "simulate: no backup s.prev"
D=(--dictionary DICT_4X4_50 --marker-size 0.04)
"$MCTRACK" detect "$WORK/s/images" "${D[@]}" --out "$WORK/d.jsonl" >/dev/null 2>&1
cp "$WORK/d.jsonl" "$WORK/d.ref"
expect_fail "--overwrite" "$MCTRACK" detect "$WORK/s.prev/images" "${D[@]}" --out "$WORK/d.jsonl"
cmp -s "$WORK/d.jsonl" "$WORK/d.ref" || fail "detect replaced d.jsonl without --overwrite"
"$MCTRACK" detect "$WORK/s.prev/images" "${D[@]}" --out "$WORK/d.jsonl" --overwrite >/dev/null 2>&1
cmp -s "$WORK/d.jsonl.prev" "$WORK/d.ref" || fail "detect --overwrite kept no backup"
cmp -s "$WORK/d.jsonl" "$WORK/d.ref" && fail "detect --overwrite did not write the new file"
# Inputs that are not regular files: refused at once (timeout: a FIFO used to block forever).
mkfifo "$WORK/fifo"
T="timeout 20"
expect_fail "FIFO" $T "$MCTRACK" recalibrate "$WORK/fifo" --out "$WORK/c"
expect_fail "character device" $T "$MCTRACK" recalibrate /dev/zero --out "$WORK/c"
expect_fail "FIFO" $T "$MCTRACK" transfer-error "$WORK/s/gt/calibration.yaml" "$WORK/fifo"
cp -r "$WORK/s/gt" "$WORK/gt_fifo" && rm "$WORK/gt_fifo/trajectory.csv" && mkfifo "$WORK/gt_fifo/trajectory.csv"
expect_fail "FIFO" $T "$MCTRACK" report "$WORK/s/gt" --truth "$WORK/gt_fifo"
cp -r "$WORK/s/images" "$WORK/img" && rm "$WORK/img/1/3.png" && mkfifo "$WORK/img/1/3.png"
expect_fail "3.png': is a FIFO" $T "$MCTRACK" detect "$WORK/img" "${D[@]}" --out "$WORK/x.jsonl"
rm "$WORK/img/1/3.png" && ln -s /dev/zero "$WORK/img/1/3.png"
expect_fail "3.png': is a character device" $T "$MCTRACK" detect "$WORK/img" "${D[@]}" --out "$WORK/x.jsonl"
rm "$WORK/img/1/3.png" && cp "$WORK/img/1/2.png" "$WORK/img/1/3.png"
rm "$WORK/img/0/calib.xml" && mkfifo "$WORK/img/0/calib.xml"
expect_fail "calib.xml': is a FIFO" $T "$MCTRACK" detect "$WORK/img" "${D[@]}" --out "$WORK/x.jsonl"
rm "$WORK/img/0/calib.xml" && printf '<?xml version="1.0"?>\n<opencv_storage>\n<camera_matrix>5</camera_matrix>\n' > "$WORK/img/0/calib.xml"
expect_fail "0/calib.xml:" $T "$MCTRACK" detect "$WORK/img" "${D[@]}" --out "$WORK/x.jsonl"
err=$($T "$MCTRACK" detect "$WORK/img" "${D[@]}" --out "$WORK/x.jsonl" 2>&1 || true)
in_text "$err" -qE 'OpenCV\(|in function|Assertion' && fail "OpenCV text reached the user: $err"
# The caliscope importer: each of its inputs a FIFO in turn (the others valid), then the video.
mkdir -p "$WORK/cs"
good_camera_array='[cameras.0]
matrix = [[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]]
distortions = [0.0, 0.0, 0.0, 0.0, 0.0]
size = [640, 480]
rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
translation = [0.0, 0.0, 0.0]'
good_charuco='columns = 4
rows = 5
square_size_override_cm = 5.0
aruco_scale = 0.75
dictionary = "DICT_4X4_50"'
good_timestamps='sync_index,cam_id,frame_index,frame_time
0,0,0,1.0'
for f in camera_array.toml charuco.toml timestamps.csv cam_0.mp4; do
  mkfifo "$WORK/cs/$f"
  expect_fail "$f': is a FIFO" $T "$MCTRACK" import caliscope "$WORK/cs" --out "$WORK/imp"
  rm "$WORK/cs/$f"
  case $f in
    camera_array.toml) echo "$good_camera_array" > "$WORK/cs/$f" ;;
    charuco.toml) echo "$good_charuco" > "$WORK/cs/$f" ;;
    timestamps.csv) echo "$good_timestamps" > "$WORK/cs/$f" ;;
  esac
done
[ ! -e "$WORK/imp" ] || fail "a failed import left $WORK/imp"
[ -z "$(ls -A "$WORK" | grep partial)" ] || fail "staging left: $(ls -A "$WORK")"
echo PASS
