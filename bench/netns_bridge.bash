# Sourced inside a fresh network namespace (unshare -n) by the scale-out benchmarks: one bridge
# br0 (10.77.0.1/24, multicast snooping off, the multicast route on it) and N detection
# namespaces, each held by a sleeping process and joined to the bridge by a veth pair
# (vf<i> on the bridge, vc<i> = 10.77.0.<i+1> inside, its multicast route on vc<i>). Nothing
# is routed anywhere else: with LCM's ttl=1 no packet leaves the machine.
# netns_bridge N HOLD_S: sets the array `kids` (the holders' pids: nsenter -t PID -n ...).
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
