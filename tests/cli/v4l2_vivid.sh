# The V4L2 backend on a real kernel: Debian's kernel booted under qemu -accel tcg with the vivid
# test driver (tests/v4l2/vm_run.sh), our mct_v4l2_check (V4l2Source, the daemon's backend) run
# inside on two vivid webcam nodes: /dev/video0 single-planar, /dev/video1 multi-planar.
# Checked on the host from each run's JSON: GREY, YUYV and Y16 frames at 320x180 — every frame
# requested, the size and format asked, no sequence gap, every sequence number accounted for,
# driver timestamps monotonic (EOF/SOE flags), increasing and one frame period apart, image
# content (Y16 reduced to 8 bits gives GREY's mean grey, the multi-planar node the single-planar
# one's); then with vivid's fault injection (half the buffers dropped, one flagged ERROR) and its
# timestamps switched to start of exposure: gaps and lost frames counted, the ERROR buffer
# skipped and counted, received + lost + ERROR = last sequence + 1, the SOE flag seen. vivid has no MJPEG (nor any compressed format): MJPEG is left to the fake-device
# unit tests (test_capture_v4l2). docs/cameras.md, "Testing V4L2 on a real kernel".
# No qemu or kernel: skipped (exit 77) with a message, but a failure when CI is set (tools/setup
# installs them there). One boot (~6-8 s CPU) and five runs of the program (~5 s CPU each under
# TCG: loading and relocating its ~140 shared libraries, OpenCV's and GDAL's, dominates).
source "$(dirname "$0")/lib.bash"
B=${MCT_BUILD_DIR:?MCT_BUILD_DIR unset}
CHECK=${MCT_V4L2_CHECK:-$B/tests/mct_v4l2_check}
SETCTRL=${MCT_V4L2_SET_CTRL:-$B/tests/mct_v4l2_set_ctrl}
VM="$SRC/tests/v4l2/vm_run.sh"
rc=0
why=$(bash "$VM" --check 2>&1) || rc=$?
if [ "$rc" -eq 77 ]; then
  case ${CI:-} in
    "" | false | 0) echo "SKIP: $why (install them with tools/setup)"; exit 77 ;;
    *) fail "CI=$CI but the VM cannot run: $why (tools/setup installs qemu and the kernel)" ;;
  esac
fi
[ "$rc" -eq 0 ] || fail "vm_run.sh --check: $why"
echo "$why"
[ -x "$CHECK" ] || fail "mct_v4l2_check not built: $CHECK"
[ -x "$SETCTRL" ] || fail "mct_v4l2_set_ctrl not built: $SETCTRL"

FPS=5  # slow enough that a loaded host stalling qemu ~50 ms loses no frame (a gap was seen at 10)
N=10
# One line per run: "RESULT <name> <exit status> <JSON>" (the program prints one JSON line).
INNER=$(cat <<EOF
run() {
  name=\$1; shift
  out=\$("$CHECK" --width 320 --height 180 --frames $N "\$@" 2>&1)
  echo "RESULT \$name \$? \$out"
}
run GREY --device /dev/video0 --format GREY --fps $FPS
run YUYV --device /dev/video0 --format YUYV --fps $FPS
run Y16 --device /dev/video0 --format Y16 --fps $FPS
run GREY-mplane --device /dev/video1 --format GREY --fps $FPS
"$SETCTRL" /dev/video0 "Percentage of Dropped Buffers=50" "Inject V4L2_BUF_FLAG_ERROR=1" \
  "Timestamp Source=1" &&
  run faults --device /dev/video0 --format GREY --fps 30
EOF
)
VIVID="n_devs=2 node_types=0x1,0x1 input_types=0x0,0x0 multiplanar=1,2"
# In the build tree, kept between runs (the unpacked kernel is cached there); the VM's outputs
# too: on the shared development VM something removed /tmp/mctrack-cli.* dirs during a run.
VMDIR="$B/tests/v4l2_vivid"
mkdir -p "$VMDIR"
rm -f "$VMDIR/vm.out" "$VMDIR/vm.err"
start=$(date +%s%N)
vrc=0
bash "$VM" --vivid "$VIVID" --timeout 400 "$VMDIR" "$INNER" >"$VMDIR/vm.out" 2>"$VMDIR/vm.err" || vrc=$?
echo "VM run: $((($(date +%s%N) - start) / 1000000)) ms wall, exit $vrc"
cat "$VMDIR/vm.out"
[ "$vrc" -eq 0 ] || fail "the VM run failed (exit $vrc): $(cat "$VMDIR/vm.err")"

python3 - "$VMDIR/vm.out" "$N" "$FPS" <<'PY' || fail "the V4L2 runs on vivid are not as expected (above)"
import json, sys
lines = [l.split(" ", 3) for l in open(sys.argv[1]) if l.startswith("RESULT ")]
runs = {name: (int(rc), json.loads(js)) for _, name, rc, js in lines}
n, fps = int(sys.argv[2]), float(sys.argv[3])
bad = []
def check(name, cond, what):
    print(("ok: " if cond else "FAIL: ") + f"{name}: {what}")
    if not cond:
        bad.append(name)
def accounted(name, j):  # vivid numbers frames from 0 at STREAMON
    check(name, j["last_sequence"] + 1 == j["frames"] + j["frames_lost"] + j["error_buffers"],
          f"sequence numbers accounted: last {j['last_sequence']} + 1 == {j['frames']} received"
          f" + {j['frames_lost']} lost + {j['error_buffers']} flagged ERROR")
for name, dev, fmt, mplane in [("GREY", "/dev/video0", "GREY", False),
                               ("YUYV", "/dev/video0", "YUYV", False),
                               ("Y16", "/dev/video0", "Y16", False),
                               ("GREY-mplane", "/dev/video1", "GREY", True)]:
    if name not in runs:
        check(name, False, "no result line")
        continue
    rc, j = runs[name]
    check(name, rc == 0 and j["ok"] and not j["errors"], f"exit {rc}, ok {j['ok']}, errors {j['errors']}")
    check(name, (j["device"], j["format"], j["width"], j["height"]) == (dev, fmt, 320, 180),
          f"{j['device']} {j['format']} {j['width']}x{j['height']}")
    check(name, j["multiplanar"] == mplane, f"multiplanar {j['multiplanar']}")
    check(name, j["frames"] == n == j["frames_requested"], f"{j['frames']} of {n} frames")
    check(name, j["sequence_gaps"] == 0 and j["frames_lost"] == 0,
          f"{j['sequence_gaps']} sequence gaps, {j['frames_lost']} frames lost")
    accounted(name, j)
    check(name, j["error_buffers"] == 0 and j["bad_payload"] == 0,
          f"{j['error_buffers']} error buffers, {j['bad_payload']} bad payloads")
    check(name, j["timestamps_monotonic"] and j["timestamp_source"] == "eof",
          f"monotonic {j['timestamps_monotonic']}, source {j['timestamp_source']}")
    check(name, j["timestamps_increasing"] and j["timestamp_regressions"] == 0,
          f"increasing {j['timestamps_increasing']}, {j['timestamp_regressions']} regressions")
    # The driver's timestamps, not arrival times: their span is (n - 1) frame periods.
    check(name, abs(j["measured_fps"] / fps - 1) < 0.2 and abs(j["driver_fps"] - fps) < 0.01,
          f"{j['measured_fps']} fps from the timestamps, driver {j['driver_fps']}, asked {fps}")
    check(name, 1 < j["mean_pixel"] < 254, f"mean grey {j['mean_pixel']} (the test pattern)")
if all(k in runs for k in ("GREY", "Y16", "GREY-mplane")):
    g, y, m = (runs[k][1]["mean_pixel"] for k in ("GREY", "Y16", "GREY-mplane"))
    check("Y16", abs(g - y) < 1, f"Y16 reduced to 8 bits: mean {y} vs GREY's {g}")
    check("GREY-mplane", abs(g - m) < 1, f"multi-planar mean {m} vs single-planar {g}")
# vivid's fault injection: half the buffers dropped (sequence numbers skipped), one flagged ERROR;
# timestamps taken at the start of exposure (V4L2_BUF_FLAG_TSTAMP_SRC_SOE).
if "faults" not in runs:
    check("faults", False, "no result line (mct_v4l2_set_ctrl failed?)")
else:
    rc, j = runs["faults"]
    check("faults", rc == 0 and j["frames"] == n, f"exit {rc}, {j['frames']} of {n} frames")
    check("faults", j["sequence_gaps"] >= 1 and j["frames_lost"] >= j["sequence_gaps"],
          f"{j['sequence_gaps']} sequence gaps, {j['frames_lost']} frames lost")
    check("faults", j["error_buffers"] == 1, f"{j['error_buffers']} buffers flagged ERROR")
    accounted("faults", j)
    check("faults", j["timestamps_monotonic"] and j["timestamp_source"] == "soe",
          f"monotonic {j['timestamps_monotonic']}, source {j['timestamp_source']} (set to SOE)")
    check("faults", j["timestamps_increasing"] and j["timestamp_regressions"] == 0,
          f"increasing {j['timestamps_increasing']}, {j['timestamp_regressions']} regressions")
sys.exit(1 if bad else 0)
PY
echo PASS
