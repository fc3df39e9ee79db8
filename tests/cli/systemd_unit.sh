# daemon/systemd/mctrackd.service: `systemd-analyze verify` prints nothing, and the offline
# `systemd-analyze security` exposure stays <= 2.0. Both run without systemd as PID 1.
# verify checks that ExecStart/ExecReload binaries exist and that the dependencies resolve, so
# the shipped unit (unchanged, ExecStart=/usr/bin/mctrackd) is verified inside a temporary root
# holding the built mctrackd as /usr/bin/mctrackd, /bin/kill and the host's system units. verify exits 0 even
# for unknown keys, so the test is "stderr and stdout empty", not the exit code.
source "$(dirname "$0")/lib.bash"
UNIT="$SRC/daemon/systemd/mctrackd.service"
MAX_EXPOSURE=2.0
command -v systemd-analyze >/dev/null || fail "systemd-analyze not installed (Debian package systemd)"
[ -f "$UNIT" ] || fail "no unit file $UNIT"
DAEMON=${MCT_BUILD_DIR:?}/daemon/mctrackd
[ -x "$DAEMON" ] || fail "mctrackd not built: $DAEMON"

make_root() {  # $1 = root dir, $2 = unit text file to install
  mkdir -p "$1/usr/bin" "$1/bin" "$1/etc/systemd/system" "$1/usr/lib/systemd"
  cp -r /usr/lib/systemd/system "$1/usr/lib/systemd/"
  cp /bin/kill "$1/bin/kill"  # ExecReload; procps
  cp "$DAEMON" "$1/usr/bin/mctrackd"  # the real daemon (verify checks that it exists)
  cp "$2" "$1/etc/systemd/system/mctrackd.service"
}
verify_in() {  # prints everything verify says about the unit in root $1
  systemd-analyze verify --man=no --generators=no --root="$1" \
    /etc/systemd/system/mctrackd.service 2>&1 || true
}

# The shipped unit keeps the installed paths.
grep -qx 'ExecStart=/usr/bin/mctrackd --config /etc/mctrack/mctrackd.yaml' "$UNIT" ||
  fail "ExecStart must be /usr/bin/mctrackd --config /etc/mctrack/mctrackd.yaml"
grep -qx 'PrivateDevices=yes' "$UNIT" && fail "PrivateDevices=yes hides the cameras"

make_root "$WORK/root" "$UNIT"
out=$(verify_in "$WORK/root")
[ -z "$out" ] || fail "systemd-analyze verify is not silent: $out"
echo "ok: systemd-analyze verify silent"

# The check itself is live: an unknown key and a missing ExecStart binary are both reported.
{ cat "$UNIT"; printf '[Service]\nBogusKey=1\n'; } >"$WORK/bad.service"
make_root "$WORK/bad" "$WORK/bad.service"
rm "$WORK/bad/usr/bin/mctrackd"
out=$(verify_in "$WORK/bad")
in_text "$out" -q "BogusKey" || fail "verify did not report an unknown key: $out"
in_text "$out" -q "/usr/bin/mctrackd" || fail "verify did not report ExecStart: $out"
echo "ok: verify reports a broken copy"

# Exposure: "→ Overall exposure level for mctrackd.service: 1.6 OK 🙂"
sec=$(cd "$WORK" && systemd-analyze security --offline=yes "$UNIT" 2>&1) ||
  fail "systemd-analyze security failed: $(printf '%s' "$sec" | tail -n 3)"
level=$(printf '%s\n' "$sec" | sed -n 's/.*Overall exposure level for mctrackd.service: \([0-9.]*\).*/\1/p')
[ -n "$level" ] || fail "no 'Overall exposure level' line: $(printf '%s' "$sec" | tail -n 3)"
awk -v l="$level" -v m="$MAX_EXPOSURE" 'BEGIN { exit !(l + 0 <= m + 0) }' ||
  fail "exposure $level > $MAX_EXPOSURE: $(in_text "$sec" '✗')"
echo "ok: exposure $level <= $MAX_EXPOSURE"
echo PASS
