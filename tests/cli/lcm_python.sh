# Cross-implementation LCM test: a C++ publisher (liblcm 1.3.1, lcm-gen C++ types) and a Python
# subscriber (PyPI lcm 1.5.3, lcm-gen Python types) exchange the sample messages over UDP
# multicast inside a fresh network namespace (only its loopback exists: nothing leaves it).
# The venv is cached in the build dir; if PyPI cannot be reached the test fails.
source "$(dirname "$0")/lib.bash"
BUILD=$(cd "$(dirname "$MCTRACK")/.." && pwd)
PUB=$BUILD/lcmtypes/lcm_publish_sample
GEN=$BUILD/lcmtypes/python
CHECK=$SRC/tests/lcm/check_samples.py
[ -x "$PUB" ] || fail "test helper not built: $PUB"
[ -f "$GEN/mctrack/__init__.py" ] || fail "generated python types missing: $GEN/mctrack"

lcm_venv
export PY PUB GEN CHECK READY=$WORK/ready
export URL='udpm://239.255.76.67:7667?ttl=0'
timeout 60 unshare -n bash -c '
  set -euo pipefail
  ip link set lo up multicast on
  ip route add 224.0.0.0/4 dev lo
  "$PY" "$CHECK" "$GEN" "$URL" "$READY" 10 &
  checker=$!
  for _ in $(seq 100); do [ -f "$READY" ] && break; sleep 0.1; done
  [ -f "$READY" ] || { echo "FAIL: python subscriber did not start" >&2; kill $checker; exit 1; }
  "$PUB" "$URL" 40 50 &
  publisher=$!
  rc=0; wait $checker || rc=$?
  kill $publisher 2>/dev/null || true
  wait $publisher 2>/dev/null || true
  exit $rc
' || fail "python did not decode the C++ messages (see above)"
echo "ok: C++ -> Python LCM round trip"
