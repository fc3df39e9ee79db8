# mctrack intrinsics: a simulated ChArUco session (tests/intrinsics/charuco_session.cc) calibrated
# back to its true intrinsics, the calib.xml written and kept, and the errors. The accuracy over
# seeds and the fisheye model are in tests/test_tools_intrinsics.cc and docs/benchmarks.md.
source "$(dirname "$0")/lib.bash"
SESSION_TOOL=${MCT_BUILD_DIR:?}/tests/mct_charuco_session
S=$WORK/session
truth=$("$SESSION_TOOL" "$S" 4 20) || fail "mct_charuco_session"
"$SESSION_TOOL" "$S" 1 5 pinhole-radtan 3 >/dev/null || fail "mct_charuco_session (5 views)"
out=$("$MCTRACK" intrinsics "$S" --camera cam4)
echo "$out"
grep -qE '^cam4: pinhole-radtan 640x480 from (1[6-9]|20) of 20 images' <<<"$out" || fail "summary: $out"
grep -qE '^RMS 0\.[0-4][0-9]* px, image coverage (9[0-9]|100) %' <<<"$out" || fail "rms/coverage: $out"
grep -qxF 'verdict: good' <<<"$out" || fail "verdict: $out"
[ -f "$S/4/calib.xml" ] || fail "no $S/4/calib.xml"
# The written file against the truth (0.2 % focal, 1 px principal point: the bound every measured seed meets, test_tools_intrinsics.cc), read as XML.
python3 - "$S/4/calib.xml" $truth <<'PY' || fail "calib.xml is not the truth"
import sys, xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
k = [float(x) for x in root.find("camera_matrix/data").text.split()]
fx, fy, cx, cy = (float(x) for x in sys.argv[2:6])
print("calib.xml:", k[0], k[4], k[2], k[5], "truth:", fx, fy, cx, cy)
assert root.find("image_width").text.strip() == "640"
assert root.find("camera_model").text.strip() == "pinhole-radtan"
assert len(root.find("distortion_coefficients/data").text.split()) == 5
assert abs(k[0] / fx - 1) < 0.002 and abs(k[4] / fy - 1) < 0.002, "focal"
assert abs(k[2] - cx) < 1.0 and abs(k[5] - cy) < 1.0, "principal point"
PY
# An existing calib.xml is kept unless --overwrite, which keeps the previous as calib.xml.prev.
expect_fail "--overwrite" "$MCTRACK" intrinsics "$S" --camera 4
"$MCTRACK" intrinsics "$S" --camera 4 --overwrite --out "$S/4/calib.xml" >/dev/null
[ -f "$S/4/calib.xml.prev" ] || fail "no calib.xml.prev after --overwrite"
"$MCTRACK" intrinsics "$S" --camera cam4 --model fisheye --out "$WORK/fisheye.xml" >"$WORK/fe.txt"
grep -qF 'cam4: fisheye-equidistant 640x480' "$WORK/fe.txt" || fail "fisheye: $(cat "$WORK/fe.txt")"
grep -qF '<camera_model>fisheye-equidistant</camera_model>' "$WORK/fisheye.xml" || fail "fisheye.xml"
# Errors: one line, nothing written.
expect_fail "too few views: 5 of 5 images show >= 6 board corners, need >= 8" \
  "$MCTRACK" intrinsics "$S" --camera cam1
[ ! -e "$S/1/calib.xml" ] || fail "calib.xml written after an error"
expect_fail "no ChArUco board charuco:5x7:0.04:0.03:DICT_5X5_100 found in any of the 20 images" \
  "$MCTRACK" intrinsics "$S" --camera cam4 --board charuco:5x7:0.04:0.03:DICT_5X5_100 --out "$WORK/x.xml"
expect_fail "unknown camera 'cam7'" "$MCTRACK" intrinsics "$S" --camera cam7
expect_fail "(cameras: cam1, cam4;" "$MCTRACK" intrinsics "$S" --camera front
expect_fail "--board 'charuco:5x7:0.04'" "$MCTRACK" intrinsics "$S" --camera cam4 --board charuco:5x7:0.04
expect_fail "the marker must be smaller than the square" \
  "$MCTRACK" intrinsics "$S" --camera cam4 --board charuco:5x7:0.03:0.04:DICT_4X4_50
expect_fail "--model 'kb8'" "$MCTRACK" intrinsics "$S" --camera cam4 --model kb8
expect_fail "not a session folder" "$MCTRACK" intrinsics "$WORK/none" --camera cam4
[ ! -e "$WORK/x.xml" ] || fail "x.xml written after an error"
echo "cli.intrinsics: ok"
