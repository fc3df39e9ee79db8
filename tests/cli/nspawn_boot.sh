# mctrackd under a real systemd (PID 1 of a systemd-nspawn container booted from the host's
# own /usr): the shipped unit (unchanged, hardening included) plus a test drop-in setting only
# MCTRACKD_TEST_HANG_AFTER_S. Checks: `systemctl start` returns (Type=notify: READY=1 came),
# is-active = active, StatusText non-empty, runs as a dynamic user, no restart while healthy
# (WATCHDOG=1 accepted for > 2 WatchdogSec), then after the hang the journal shows the
# watchdog timeout about WatchdogSec after the hang, NRestarts >= 1, active again; power off.
# mctrack record through the running service as an operator (group mctrack: the session handed
# over, the operator's own files, no copy left in the StateDirectory) and as a user outside the
# group (refused). Needs root, systemd-nspawn (systemd-container), overlayfs. ~25 s.
#
# The container: a temp root with a minimal /etc (os-release, passwd, group, machine-id: no
# first-boot presets, nothing enabled but the test driver), /usr = overlay of the host's /usr
# and a staging /usr holding mctrackd and the unit, --private-network (memq:// LCM needs no
# network), --register=no --keep-unit (no machined / systemd on the host).
source "$(dirname "$0")/lib.bash"
B=${MCT_BUILD_DIR:?MCT_BUILD_DIR unset}
D="$B/daemon/mctrackd"
UNIT="$SRC/daemon/systemd/mctrackd.service"
HANG=12  # s after start: the recordings (~3-5 s) and ~3 healthy WatchdogSec=2 periods at least
[ "$(id -u)" -eq 0 ] || fail "needs root (systemd-nspawn)"
command -v systemd-nspawn >/dev/null || fail "systemd-nspawn not installed (systemd-container)"
[ -x "$D" ] || fail "no mctrackd at $D"
WD=$(sed -n 's/^WatchdogSec=\([0-9]*\)$/\1/p' "$UNIT")
[ -n "$WD" ] || fail "no WatchdogSec=N (seconds) in $UNIT"

# Staged /usr: what the package installs that the test needs.
S="$WORK/stage"
install -D -m 0755 "$D" "$S/usr/bin/mctrackd"
install -D -m 0644 "$UNIT" "$S/usr/lib/systemd/system/mctrackd.service"
install -D -m 0755 "$SRC/tests/systemd/nspawn_inner.sh" "$S/usr/libexec/mctrack-test/inner.sh"
install -D -m 0755 "$MCTRACK" "$S/usr/bin/mctrack"
# The image I/O plugin, where the package puts it (<bin>/../lib/mctrack): the recording's PNGs.
install -D -m 0644 "$B/lib/mctrack/libmct_imageio_opencv.so" \
  "$S/usr/lib/mctrack/libmct_imageio_opencv.so"

# Root: /usr is the overlay mount point; bin, lib, ... are the merged-/usr symlinks.
R="$WORK/root"
mkdir -p "$WORK/results"
mkdir -p "$R"/{usr,etc,var,tmp,root,run,dev,proc,sys,results}
for l in bin lib lib64 sbin; do [ -L "/$l" ] && ln -s "usr/$l" "$R/$l"; done
cp /usr/lib/os-release "$R/etc/os-release"  # nspawn looks for it before mounting /usr
cp -a /etc/alternatives "$R/etc/"  # /usr/bin/awk and friends point through it
# op: an operator (group mctrack); outsider: a user who is not. Each has a home to record into.
printf '%s\n' 'root:x:0:0:root:/root:/bin/bash' 'messagebus:x:100:101::/nonexistent:/usr/sbin/nologin' \
  'op:x:1001:1001::/home/op:/bin/bash' 'outsider:x:1002:1002::/home/outsider:/bin/bash' >"$R/etc/passwd"
for u in op:1001 outsider:1002; do
  install -d -m 0755 -o "${u#*:}" -g "${u#*:}" "$R/home/${u%%:*}"
done
# mctrack: the operators' group, as the package's sysusers.d/mctrack.conf creates it (the unit's
# SupplementaryGroups= needs it; the control socket is given to it).
printf 'root:x:0:\nvideo:x:44:\nmessagebus:x:101:\nsystemd-journal:x:999:\nmctrack:x:998:op\nop:x:1001:\noutsider:x:1002:\n' >"$R/etc/group"
printf 'root:*::0:99999:7:::\n' >"$R/etc/shadow"
printf 'passwd: files systemd\ngroup: files systemd\nshadow: files\n' >"$R/etc/nsswitch.conf"
od -An -N16 -tx1 /dev/urandom | tr -d ' \n' >"$R/etc/machine-id"
echo >>"$R/etc/machine-id"
mkdir -p "$R/etc/systemd/system/multi-user.target.wants" "$R/etc/systemd/system/mctrackd.service.d"
cat >"$R/etc/systemd/system/mctrackd.service.d/test.conf" <<EOF
# Test only: the hang fault (the tracker thread blocks $HANG s after start).
[Service]
Environment=MCTRACKD_TEST_HANG_AFTER_S=$HANG
EOF
cat >"$R/etc/systemd/system/mct-test.service" <<EOF
[Unit]
Description=mctrackd under systemd: test driver
After=multi-user.target
[Service]
Type=oneshot
ExecStart=/usr/libexec/mctrack-test/inner.sh $HANG $WD
StandardOutput=journal+console
EOF
ln -s ../mct-test.service "$R/etc/systemd/system/multi-user.target.wants/mct-test.service"
# No login prompt on the console: agetty there is not part of the test, and a power-off that
# waited 90 s (DefaultTimeoutStopSec) in ~1 of 4 runs never showed console-getty stopped.
ln -s /dev/null "$R/etc/systemd/system/console-getty.service"
# Other units' stop jobs get 15 s instead of 90 (one CI run took 105 s in all, cause not seen);
# mctrackd.service sets its own TimeoutStopSec, which this does not change.
mkdir -p "$R/etc/systemd/system.conf.d"
printf '[Manager]\nDefaultTimeoutStopSec=15s\n' >"$R/etc/systemd/system.conf.d/test.conf"

# The sim config: 5 sim cameras of the paper rig, ground-truth calibration, in-process LCM.
"$MCTRACK" simulate --preset paper-r0.9 --seed 1 --out "$WORK/sim" --no-images --corners exact \
  >"$WORK/simulate.log" 2>&1 || fail "mctrack simulate: $(tail -n 3 "$WORK/simulate.log")"
mkdir -p "$R/etc/mctrack"
cp "$WORK/sim/gt/calibration.yaml" "$R/etc/mctrack/calibration.yaml"
{
  echo "calibration: calibration.yaml"
  echo "lcm: {url: \"memq://\"}"
  echo "cameras:"
  for i in 0 1 2 3 4; do
    echo "  - {id: cam$i, backend: sim, params: {preset: paper-r0.9, fps: 30, preload_frames: 30, seed: 1}}"
  done
} >"$R/etc/mctrack/mctrackd.yaml"
chmod 0755 "$R/etc/mctrack" && chmod 0644 "$R/etc/mctrack"/*
"$D" --check-config "$R/etc/mctrack/mctrackd.yaml" || fail "mctrackd --check-config rejects the config"

t0=$(date +%s.%N)
rc=0
timeout -k 10 120 systemd-nspawn --quiet -D "$R" --overlay-ro="/usr:$S/usr:/usr" \
  --bind="$WORK/results:/results" --private-network --register=no --keep-unit \
  --link-journal=no -b systemd.log_time=1 </dev/null >"$WORK/boot.log" 2>&1 || rc=$?
t1=$(date +%s.%N)
boot_s=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')
# status.txt is the driver's last file: from then on it is the poweroff (stops mctrackd).
off_s=$(awk -v a="$(stat -c %.Y "$WORK/results/status.txt" 2>/dev/null || echo "$t1")" -v b="$t1" \
  'BEGIN { printf "%.1f", b - a }')
res="$WORK/results/result"
get() { sed -n "s/^$1=//p" "$res" | tail -n 1; }
context() {
  echo "--- result:"; cat "$res" 2>/dev/null
  echo "--- mctrackd journal:"; grep -E 'mctrackd' "$WORK/results/journal.txt" 2>/dev/null | tail -n 25
  echo "--- console:"; tail -n 15 "$WORK/boot.log"
}
[ -f "$res" ] || fail "no result from inside the container (nspawn exit $rc): $(context)"
[ "$rc" -eq 0 ] || fail "systemd-nspawn exit $rc after $boot_s s: $(context)"
[ "$(get result)" = done ] || fail "in-container test: $(get result): $(context)"
[ "$(get active)" = active ] || fail "not active after systemctl start: $(context)"
[ -n "$(get status_text)" ] || fail "StatusText empty: $(context)"
# RuntimeDirectory=mctrack: the control socket of `mctrack record`, 0660 and group mctrack.
[ "$(get control_socket)" = "660 mctrack" ] ||
  fail "/run/mctrack/control.sock: '$(get control_socket)', want '660 mctrack': $(context)"
# mctrack record through the DynamicUser service: the operator gets the session as their own
# files, the service keeps no copy; the outsider is refused and gets nothing.
[ "$(get record_op_rc)" = 0 ] || fail "mctrack record as operator: exit $(get record_op_rc): $(tail -n 5 "$WORK/results/record_op.log")"
grep -q 'through the running mctrackd' "$WORK/results/record_op.log" ||
  fail "mctrack record did not go through the service: $(tail -n 5 "$WORK/results/record_op.log")"
[ "$(get record_op_pngs)" -ge 5 ] || fail "operator's session has $(get record_op_pngs) images"
[ "$(get record_op_owner)" = op ] || fail "operator's session owned by '$(get record_op_owner)', want op"
[ "$(get state_sessions)" = 0 ] || fail "$(get state_sessions) session(s) left in the service's StateDirectory"
[ "$(get record_outsider_rc)" != 0 ] || fail "mctrack record as a user outside group mctrack succeeded"
[ "$(get record_outsider_owner)" = none ] || fail "the outsider got a session"
grep -qi 'permission denied\|refused' "$WORK/results/record_outsider.log" ||
  fail "outsider's refusal does not say why: $(cat "$WORK/results/record_outsider.log")"
echo "ok: record through the service as operator ($(get record_op_pngs) images in $(get record_op_s) s, owned by op); outsider refused: $(head -c 200 "$WORK/results/record_outsider.log")"
[ "$(get watchdog_usec)" = "${WD}s" ] || fail "WatchdogUSec $(get watchdog_usec), want ${WD}s"
user=$(get user)
[ -n "$user" ] && [ "$user" != root ] || fail "mctrackd runs as '$user', want a dynamic user"
num() { [[ $(get "$1") =~ ^[0-9]+(\.[0-9]+)?$ ]] || fail "$1 '$(get "$1")' is not a number: $(context)"; }
num start_s && num healthy_until && num restarted_at
# The healthy stretch must span several watchdog periods, or "no restart" proves nothing.
start_s=$(get start_s)
awk -v t="$(get healthy_until)" -v h="$HANG" 'BEGIN { exit !(t >= h - 0.5) }' ||
  fail "healthy only until $(get healthy_until) s"
awk -v s="$start_s" -v h="$HANG" -v w="$WD" 'BEGIN { exit !(h - s >= 2 * w) }' ||
  fail "start took $start_s s: healthy window < 2 WatchdogSec before the hang at $HANG s"
[ "$(get nrestarts)" -ge 1 ] || fail "NRestarts $(get nrestarts)"
[ "$(get active_after_restart)" = active ] || fail "not active again after the restart: $(context)"
[ "$(get main_pid_after)" != "$(get main_pid)" ] || fail "same MainPID after the restart"
J="$WORK/results/journal.txt"
wline=$(grep -m1 'mctrackd.service: Watchdog timeout' "$J") || fail "journal has no watchdog timeout: $(context)"
grep -q "mctrackd.service: Failed with result 'watchdog'" "$J" || fail "no \"Failed with result 'watchdog'\""
# The last WATCHDOG=1 comes at most WatchdogSec/2 (+ watchdog.stall_ms) before the hang, and
# systemd kills WatchdogSec after it.
started=$(grep -m1 'Starting mctrackd.service' "$J" | sed -n 's/^\[ *\([0-9.]*\)\].*/\1/p')
killed=$(printf '%s' "$wline" | sed -n 's/^\[ *\([0-9.]*\)\].*/\1/p')
[ -n "$started" ] && [ -n "$killed" ] || fail "journal timestamps: '$started' '$killed'"
after=$(awk -v a="$started" -v b="$killed" 'BEGIN { printf "%.2f", b - a }')
# mctrackd counts the fault from its pipeline start, before READY=1 (start_s) but after exec.
awk -v x="$after" -v h="$HANG" -v w="$WD" -v s="$start_s" \
  'BEGIN { exit !(x >= h + w / 2 - 0.3 && x <= h + s + w + 1) }' ||
  fail "watchdog fired $after s after start, want HANG + [WatchdogSec/2, start time + WatchdogSec]"
[ "$(get NoNewPrivs)" = 1 ] && [ "$(get Seccomp)" = 2 ] && [ "$(get CapEff)" = 0000000000000000 ] &&
  [ "$(get CapBnd)" = 0000000000000000 ] ||
  fail "hardening not applied: NoNewPrivs=$(get NoNewPrivs) Seccomp=$(get Seccomp) CapEff=$(get CapEff) CapBnd=$(get CapBnd)"
echo "ok: NoNewPrivs=1, seccomp filter on, no capabilities (effective and bounding)"
# DevicePolicy=closed: only the DeviceAllow= majors (video4linux is char 81), not "a *:* rwm".
devs=$(get devices)
if [ -n "$devs" ]; then
  in_text "$devs" -q 'a \*:\* rwm' && fail "device cgroup allows everything: $devs"
  in_text "$devs" -q 'c 81:\* rw' || fail "device cgroup lacks video4linux (c 81:* rw): $devs"
  echo "ok: device cgroup: $devs"
else
  # On a cgroup-v1 host nspawn delegates only name=systemd: the service stays in devices:/
  # (read-only, the host's), so systemd cannot apply DevicePolicy= there.
  echo "note: DevicePolicy= not enforced here (service cgroups: $(get cgroups))"
fi
grep -q 'does not support BPF/cgroup firewalling' "$WORK/boot.log" &&
  echo "note: this host has no cgroup-BPF firewall: IPAddressDeny=/Allow= are not enforced here"
echo "ok: active after systemctl start in $start_s s as user $user, StatusText '$(get status_text)'"
echo "ok: ${wline#*]} at +$after s (hang at $HANG s, WatchdogSec=$WD); NRestarts=$(get nrestarts), active again"
# Power-off is not what this test is about, but a hang past systemd's own stop timeouts is a
# bug. Before console-getty was masked (above), about 1 in 4 power-offs here took 90 s
# (= DefaultTimeoutStopSec) with console-getty's stop never reported; a slow power-off is still
# reported (with the units stopping) and only one beyond systemd's own timeout fails.
if ! awk -v x="$off_s" 'BEGIN { exit !(x <= 20) }'; then
  echo "note: slow poweroff ($off_s s); units stopping:"
  grep -aE 'Stopping|stop job|timed out|Killing' "$WORK/boot.log" | sed 's/\x1b\[[0-9;]*m//g' | tail -n 20
fi
awk -v x="$off_s" 'BEGIN { exit !(x <= 100) }' || fail "poweroff took $off_s s: $(tail -n 30 "$WORK/boot.log")"
echo "ok: boot + test + poweroff in $boot_s s (poweroff $off_s s)"
echo PASS
