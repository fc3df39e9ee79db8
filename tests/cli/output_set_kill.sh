# recalibrate --out under kill -9 at random moments, 50 times: the output set (and its .prev
# backup) is always wholly the old set or wholly the new one, file by file, and the staging
# directories of killed runs are cleaned up by the next run.
source "$(dirname "$0")/lib.bash"
"$MCTRACK" simulate --preset rig3 --frames 40 --seed 1 --no-images --corners exact --out "$WORK/a" >/dev/null 2>&1
"$MCTRACK" simulate --preset rig3 --frames 100 --seed 2 --no-images --corners exact --out "$WORK/b" >/dev/null 2>&1
# Fingerprint of a set: sha256 of every file; summary.json without its two wall-time fields.
fingerprint() {
  local d=$1 f
  [ -d "$d" ] || { echo "absent"; return; }
  for f in $(cd "$d" && ls -A | sort); do
    if [ "$f" = summary.json ]; then  # printed one key per line
      grep -vE '"(init|solve)_seconds"' "$d/$f" | sha256sum | sed "s/-\$/$f/"
    else
      (cd "$d" && sha256sum "$f")
    fi
  done | sha256sum | cut -c1-16
}
start=$(date +%s.%N)
"$MCTRACK" recalibrate "$WORK/a/detections.jsonl" --out "$WORK/ref_a" >/dev/null 2>&1
"$MCTRACK" recalibrate "$WORK/b/detections.jsonl" --out "$WORK/ref_b" >/dev/null 2>&1
run_s=$(python3 -c "import sys; print((float(sys.argv[2]) - float(sys.argv[1])) / 2)" "$start" "$(date +%s.%N)")
A=$(fingerprint "$WORK/ref_a"); B=$(fingerprint "$WORK/ref_b")
[ "$A" != "$B" ] || fail "the two reference sets are identical"
cp -r "$WORK/ref_a" "$WORK/cal"
old=0 new=0
for i in $(seq 50); do
  cur=$(fingerprint "$WORK/cal")
  if [ "$cur" = "$A" ]; then next=b; else next=a; fi
  "$MCTRACK" recalibrate "$WORK/$next/detections.jsonl" --out "$WORK/cal" --overwrite >/dev/null 2>&1 &
  pid=$!
  # Anywhere from at once to well after the run would have ended by itself (if unloaded).
  sleep "$(awk -v r=$RANDOM -v t="$run_s" 'BEGIN { printf "%.3f", 2.5 * t * r / 32767 }')"
  kill -9 "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  got=$(fingerprint "$WORK/cal")
  [ "$got" = "$A" ] || [ "$got" = "$B" ] || fail "run $i: cal is neither set: $(ls -la "$WORK/cal")"
  if [ "$got" = "$cur" ]; then old=$((old + 1)); else new=$((new + 1)); fi
  if [ -e "$WORK/cal.prev" ]; then
    p=$(fingerprint "$WORK/cal.prev")
    [ "$p" = "$A" ] || [ "$p" = "$B" ] || fail "run $i: cal.prev is neither set"
  fi
done
echo "50 kill -9 runs: $old left the old set, $new the new one; every file of every set checked"
[ "$old" -gt 0 ] && [ "$new" -gt 0 ] || fail "all runs ended the same way: the test proves nothing"
# A last complete run removes the staging directories the killed runs left.
"$MCTRACK" recalibrate "$WORK/a/detections.jsonl" --out "$WORK/cal" --overwrite >/dev/null 2>&1
[ "$(fingerprint "$WORK/cal")" = "$A" ] || fail "final run did not write set a"
left=$(ls -A "$WORK" | grep partial || true)
[ -z "$left" ] || fail "staging directories left behind: $left"
echo PASS
