# A full disk during recalibrate --out: a clear one-line error, the old set intact, no temp
# files or staging directories left. On a small tmpfs mounted in a private mount namespace
# (unshare -m; needs root, as CI runs).
source "$(dirname "$0")/lib.bash"
if [ "$(id -u)" != 0 ]; then echo "SKIP: needs root for unshare -m + mount"; exit 0; fi
"$MCTRACK" simulate --preset rig3 --frames 20 --seed 1 --no-images --corners exact --out "$WORK/a" >/dev/null 2>&1
"$MCTRACK" simulate --preset rig3 --frames 400 --seed 2 --no-images --corners exact --out "$WORK/b" >/dev/null 2>&1
mkdir -p "$WORK/small"
export MCTRACK WORK
unshare -m bash -euo pipefail -c '
  fail() { echo "FAIL: $*" >&2; exit 1; }
  mount -t tmpfs -o size=256k tmpfs "$WORK/small"
  D=$WORK/small
  "$MCTRACK" recalibrate "$WORK/a/detections.jsonl" --out "$D/cal" >/dev/null 2>&1
  (cd "$D/cal" && sha256sum *) > "$WORK/old.sha"
  # Leave about 16 KiB free: the new trajectory.csv (400 frames) needs far more.
  avail=$(df -B1 --output=avail "$D" | tail -n 1)
  head -c $((avail - 16384)) /dev/zero > "$D/filler" || true
  for extra in "--overwrite" ""; do
    out=$D/cal; [ -z "$extra" ] && out=$D/new
    rc=0
    err=$("$MCTRACK" recalibrate "$WORK/b/detections.jsonl" --out "$out" $extra 2>&1 >/dev/null) || rc=$?
    [ $rc -ne 0 ] || fail "recalibrate on a full disk succeeded"
    last=$(printf "%s\n" "$err" | tail -n 1)
    grep -qE "^mctrack recalibrate: error: .*No space left on device" <<<"$last" ||
      fail "unclear error: $last"
    echo "ok (exit $rc): $last"
    (cd "$D/cal" && sha256sum -c --quiet "$WORK/old.sha") || fail "the old set was changed"
    left=$(ls -A "$D" | grep -vxE "cal|filler" || true)
    [ -z "$left" ] || fail "left behind on the full disk: $left"
    [ -z "$(ls -A "$D/cal" | grep -vxE "calibration.yaml|trajectory.csv|summary.json")" ] ||
      fail "temp files in the old set: $(ls -A "$D/cal")"
  done
'
echo PASS
