# Shared start-up of the scale-out tests (tests/cli/daemon_scaleout*.sh) and benchmarks
# (bench/scaleout*.sh), sourced inside a fresh network namespace (unshare -n). Expects PY (a
# python with PyPI lcm), GEN (the generated Python types), SRC (the source tree) and, for
# start_fusion, D (mctrackd).

# netns_lo: multicast on loopback only (the tests: ttl=0, one namespace).
netns_lo() {
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
}

# netns_bridge N HOLD_S: one bridge br0 (10.77.0.1/24, multicast snooping off, the multicast
# route on it) and N detection namespaces, each held by a sleeping process and joined to the
# bridge by a veth pair (vf<i> on the bridge, vc<i> = 10.77.0.<i+1> inside, its multicast route
# on vc<i>). Nothing is routed anywhere else: with LCM's ttl=1 no packet leaves the machine.
# Sets the array `kids` (the holders' pids: nsenter -t PID -n ...).
netns_bridge() {
  local n=$1 hold=$2 i kid
  ip link set lo up
  ip link add br0 type bridge mcast_snooping 0
  ip addr add 10.77.0.1/24 dev br0
  ip link set br0 up
  ip route add 224.0.0.0/4 dev br0
  kids=()
  for ((i = 1; i <= n; i++)); do
    unshare -n sleep "$hold" &
    kid=$!
    kids+=("$kid")
    sleep 0.1
    ip link add vf$i type veth peer name vc$i
    ip link set vc$i netns "$kid"
    ip link set vf$i master br0 up
    nsenter -t "$kid" -n sh -c "ip link set lo up; ip link set vc$i up; \
      ip addr add 10.77.0.$((i + 1))/24 dev vc$i; ip route add 224.0.0.0/4 dev vc$i"
  done
}

# start_pose_recorder CSV READY_FILE TIMEOUT_S [pose_recorder.py args...]: the independent
# subscriber (tests/lcm/pose_recorder.py) in the background, `rec` = its pid; returns once it
# subscribed (fails after 10 s).
start_pose_recorder() {
  local csv=$1 ready=$2 timeout=$3
  shift 3
  "$PY" "$SRC/tests/lcm/pose_recorder.py" --types "$GEN" --csv "$csv" --timeout "$timeout" \
    --ready "$ready" "$@" &
  rec=$!
  for _ in $(seq 100); do [ -f "$ready" ] && break; sleep 0.1; done
  [ -f "$ready" ] || { echo "FAIL: python subscriber did not start" >&2; return 1; }
}

# start_fusion CONFIG LOG [mctrackd args...]: the fusion node in the background, `fuse` = its
# pid, `cal` = the calibration id it logs at start (the replaying nodes send it); fails if it
# does not log one within 10 s.
start_fusion() {
  local config=$1 log=$2
  shift 2
  "$D" --config "$config" "$@" 2>"$log" &
  fuse=$!
  for _ in $(seq 100); do grep -q "calibration [0-9a-f]*$" "$log" && break; sleep 0.1; done
  cal=$(grep -o "calibration [0-9a-f]*$" "$log" | head -1 | cut -d" " -f2)
  [ -n "$cal" ] || { echo "FAIL: the fusion node did not start: $(tail -3 "$log")" >&2; return 1; }
}

# udp_drops: every UDP socket of this namespace bound to a port below 10000 (LCM's): "port P
# recv_q BYTES rcvbuf BYTES drops N PROCESS" (ss -m: drops = datagrams the kernel dropped
# because the socket's receive buffer was full).
udp_drops() {
  ss -uanpmO | sed -nE 's/.*:([0-9]{1,4}) +[^ ]+ +users:\(\("([^"]+)".*skmem:\(r([0-9]+),rb([0-9]+),.*,d([0-9]+)\).*/port \1 recv_q \3 rcvbuf \4 drops \5 \2/p'
}

# thread_policies PID: one line per thread of process PID, "NAME POLICY PRIORITY" (from
# /proc/PID/task/TID/stat: policy 0 = SCHED_OTHER, 1 = SCHED_FIFO; the real-time priority).
thread_policies() {
  python3 - "$1" <<'PY'
import os, sys
pid = sys.argv[1]
for tid in sorted(os.listdir("/proc/%s/task" % pid), key=int):
    try:
        stat = open("/proc/%s/task/%s/stat" % (pid, tid)).read()
    except OSError:
        continue  # ended meanwhile
    name = stat[stat.index("(") + 1:stat.rindex(")")]
    f = stat[stat.rindex(")") + 2:].split()  # f[0] is field 3 (state)
    print(name.replace(" ", "_"), f[38], f[37])  # fields 41 (policy) and 40 (rt_priority)
PY
}

# expect_fifo FILE PRIORITY NAME...: every thread NAME (a regular expression matching the
# whole name) listed in FILE (thread_policies) is SCHED_FIFO at PRIORITY, and there is one.
expect_fifo() {
  local file=$1 prio=$2 name
  shift 2
  for name in "$@"; do
    awk -v n="^$name\$" -v p="$prio" '$1 ~ n {seen = 1; if ($2 != 1 || $3 != p) bad = bad " " $0}
      END {if (!seen) {print "no thread " n; exit 1} if (bad) {print "not SCHED_FIFO " p ":" bad; exit 1}}' \
      "$file" || return 1
  done
}
