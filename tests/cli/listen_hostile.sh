# mctrack listen on hostile LCM traffic, replayed from an LCM log (file:// url: no network):
# malformed object_pose_t messages (negative array length, zero / negative string length,
# truncated) are skipped and counted instead of crashing; ids holding terminal escape sequences
# or invalid UTF-8 are printed escaped, in text, JSON and CSV. Messages are variants of the
# sample pose of tests/lcm/sample_messages.h (its encoding: tests/fuzz/corpus/listen/pose_text).
source "$(dirname "$0")/lib.bash"

# make_log OUT CASE...: an LCM log of the sample pose edited per CASE, then one intact pose.
make_log() {
  python3 - "$SRC/tests/fuzz/corpus/listen/pose_text" "$@" <<'PY'
import struct, sys
good = open(sys.argv[1], "rb").read()[1:]  # byte 0 is the fuzz harness's mode byte
ID_AT, CAMS_AT = 24, 383  # object_id's int32 length, num_cameras (int16), in the sample pose
assert good[ID_AT:ID_AT + 11] == b"\0\0\0\x07wand_2\0" and good[CAMS_AT:CAMS_AT + 2] == b"\0\3"

def with_id(new_id):
    return good[:ID_AT] + struct.pack(">i", len(new_id) + 1) + new_id + b"\0" + good[ID_AT + 11:]

cases = {
    "neg_cameras": good[:CAMS_AT] + struct.pack(">h", -1) + good[CAMS_AT + 2:],
    "zero_strlen": good[:ID_AT] + struct.pack(">i", 0) + good[ID_AT + 4:],
    "min_strlen": good[:ID_AT] + struct.pack(">i", -2**31) + good[ID_AT + 4:],
    "huge_strlen": good[:ID_AT] + struct.pack(">i", 2**31 - 1) + good[ID_AT + 4:],
    "truncated": good[:200],
    "escape_id": with_id(b"evil\x1b[2J\x1b]0;owned\x07\r\n"),
    "bad_utf8_id": with_id(b"caf\xe9\xff"),
}
out = open(sys.argv[2], "wb")
for n, name in enumerate(sys.argv[3:] + ["good"]):
    data = good if name == "good" else cases[name]
    ch = b"MCTRACK_POSE_x"
    out.write(struct.pack(">IqqII", 0xEDA1DA01, n, 1000, len(ch), len(data)) + ch + data)
PY
}

# listen_log NAME ARGS...: listen to $WORK/NAME.lcm; stdout in $WORK/NAME.out, stderr .err.
listen_log() {
  local name=$1; shift
  local rc=0
  timeout 20 "$MCTRACK" listen --url "file://$WORK/$name.lcm?speed=0" "$@" \
    >"$WORK/$name.out" 2>"$WORK/$name.err" || rc=$?
  [ "$rc" -eq 0 ] || fail "listen on $name.lcm exited $rc: $(tail -c 400 "$WORK/$name.err")"
}

# Malformed messages: skipped with one warning, counted, the intact pose after them printed.
make_log "$WORK/bad.lcm" neg_cameras zero_strlen min_strlen huge_strlen truncated
listen_log bad
grep -q "summary: 1 poses, 0 status messages in .*, 5 malformed messages skipped" "$WORK/bad.out" ||
  fail "summary lacks the malformed count: $(cat "$WORK/bad.out")"
grep -q "^wand_2 *TRACKING" "$WORK/bad.out" || fail "intact pose not printed: $(cat "$WORK/bad.out")"
[ "$(grep -c "malformed object_pose_t message skipped" "$WORK/bad.err")" -eq 1 ] ||
  fail "want one warning: $(cat "$WORK/bad.err")"
listen_log bad --json
python3 - "$WORK/bad.out" <<'PY' || fail "--json summary of bad.lcm"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
assert lines[-1]["type"] == "summary" and lines[-1]["malformed_messages"] == 5, lines[-1]
assert [l["type"] for l in lines] == ["pose", "summary"], lines
PY
echo "ok: 5 malformed poses skipped and counted, text and --json"

# Hostile ids: no control byte (ESC, BEL, CR) and no invalid UTF-8 reaches stdout or the CSV.
make_log "$WORK/ids.lcm" escape_id bad_utf8_id
for mode in text json; do
  args=(--csv "$WORK/ids.csv")
  [ $mode = json ] && args+=(--json)
  listen_log ids "${args[@]}"
  for f in "$WORK/ids.out" "$WORK/ids.csv"; do
    python3 - "$f" <<'PY' || fail "$mode: unsafe bytes in $f: $(head -c 600 "$f" | od -c | head)"
import sys
b = open(sys.argv[1], "rb").read()
b.decode("utf-8")  # raises on invalid UTF-8
bad = [c for c in b if c < 0x20 and c != 0x0A]
assert not bad, bad
PY
  done
  for want in 'evil\x1b[2J\x1b]0;owned\x07\x0d\x0a' 'caf\xe9\xff'; do
    [ $mode = json ] && want=${want//\\/\\\\}  # JSON escapes the backslashes once more
    grep -qF -- "$want" "$WORK/ids.out" || fail "$mode: lacks $want: $(cat "$WORK/ids.out")"
  done
  [ "$(wc -l <"$WORK/ids.csv")" -eq 4 ] || fail "$mode: CSV rows: $(cat "$WORK/ids.csv")"
done
echo "ok: ids with escape sequences and invalid UTF-8 printed escaped (text, --json, --csv)"
