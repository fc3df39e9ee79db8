# start_fake K [LOST_RATIO]: our fake GigE camera K (mct_fake_gige serving $WORK/s/images/K) in a
# new network namespace joined to the current one by a veth pair vhN (10.77.N.1, here) <-> vfN
# (10.77.N.2, the fake's), N = K + 1; sets FAKE_PID[K] (kill it and the namespace and its veth
# go). Needs FAKE (the binary) and WORK; run as root inside the test's own namespace. FAKE_MTU
# (default: the kernel's 1500) sets both ends' MTU, e.g. 9000 for jumbo frames. FILL_LOG set: the
# fake writes $WORK/fillK.txt at its exit (mct_fake_gige --fill-log). FAKE_RT=P: the fakes run
# SCHED_FIFO P (chrt; all their threads), as a camera's own hardware would not wait for the host.
declare -A FAKE_PID
# aravis_rig N FPS [WxH]: $WORK/s = one simulated frame of paper-r0.9 (rendered images, ground
# truth) and $WORK/mctrackd.yaml = its cameras cam0..cam(N-1) on the fakes' addresses, software
# trigger. WxH (default 640x480) other than the preset's: the same rig and scene with each
# camera's image and focal length scaled by W/640 and the principal point moved to the new
# centre (e.g. 1280x1024: twice the pixels per marker, a taller field of view). ARAVIS_PARAMS
# (e.g. "packet_size: 8192") and CAMERA_KEYS (e.g. "rt_priority: 10") are appended to each
# camera's params: and camera entry.
# RIG_FRAMES (default 1: a static scene) frames are rendered; with SCENE_FPS set, start_fake's
# cameras show them as a moving scene on the trigger grid (mct_fake_gige --scene-fps: back and
# forth, 0 .. RIG_FRAMES-1 .. 0, one frame per trigger).
aravis_rig() {
  "$MCTRACK" simulate --preset paper-r0.9 --seed 1 --frames "${RIG_FRAMES:-1}" --out "$WORK/s" \
    >/dev/null
  if [ -n "${3:-}" ] && [ "$3" != 640x480 ]; then
    python3 - "$WORK/s/scene.yaml" "$3" <<'PY'
import re, sys
path, (w, h) = sys.argv[1], map(int, sys.argv[2].split("x"))
k = w / 640.0
def scale(m):
    fx, fy, cx, cy = (float(v) for v in m.group(1).split(","))
    return "K: [%r, %r, %r, %r]" % (fx * k, fy * k, cx * k + (w - 640 * k) / 2, cy * k + (h - 480 * k) / 2)
t = open(path).read()
t = re.sub(r"width: 640", "width: %d" % w, t)
t = re.sub(r"height: 480", "height: %d" % h, t)
t = re.sub(r"K: \[([^\]]*)\]", scale, t)
open(path, "w").write(t)
PY
    mv "$WORK/s/scene.yaml" "$WORK/scene.yaml"
    rm -rf "$WORK/s"
    "$MCTRACK" simulate --scene "$WORK/scene.yaml" --seed 1 --frames "${RIG_FRAMES:-1}" \
      --out "$WORK/s" >/dev/null
  fi
  {
    echo "calibration: $WORK/s/gt/calibration.yaml"
    echo "cameras:"
    for k in $(seq 0 $(($1 - 1))); do
      echo "  - {id: cam$k, backend: aravis, params: {device: 10.77.$((k + 1)).2, fps: $2${ARAVIS_PARAMS:+, $ARAVIS_PARAMS}}${CAMERA_KEYS:+, $CAMERA_KEYS}}"
    done
  } > "$WORK/mctrackd.yaml"
}
start_fake() {
  local k=$1 n=$(($1 + 1)) lost=${2:-0}
  rm -f "$WORK/go$k" "$WORK/ready$k"
  unshare -n bash -c "ip link set lo up
    while [ ! -f $WORK/go$k ]; do sleep 0.02; done
    ip addr add 10.77.$n.2/24 dev vf$n && ip link set vf$n ${FAKE_MTU:+mtu $FAKE_MTU} up
    exec ${FAKE_RT:+chrt -f $FAKE_RT} $FAKE --iface 10.77.$n.2 --serial GV0$n --images $WORK/s/images/$k \
      --ready $WORK/ready$k --lost-ratio $lost ${SCENE_FPS:+--scene-fps $SCENE_FPS} \
      ${FILL_LOG:+--fill-log $WORK/fill$k.txt}" \
    2>>"$WORK/fake$k.log" &
  local pid=$! me
  me=$(readlink /proc/self/ns/net)
  for _ in $(seq 100); do [ "$(readlink /proc/$pid/ns/net)" != "$me" ] && break; sleep 0.02; done
  ip link add vh$n type veth peer name vf$n netns $pid
  ip addr add 10.77.$n.1/24 dev vh$n
  ip link set vh$n ${FAKE_MTU:+mtu $FAKE_MTU} up
  touch "$WORK/go$k"
  for _ in $(seq 200); do [ -f "$WORK/ready$k" ] && break; sleep 0.02; done
  [ -f "$WORK/ready$k" ] || { echo "FAIL: fake camera $k did not start" >&2; return 1; }
  FAKE_PID[$k]=$pid
}
