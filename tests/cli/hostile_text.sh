# Untrusted text reaching output: a file name that is not UTF-8 must not crash a JSON writer
# (nlohmann threw type_error 316 after the calibration was written, so summary.json was lost),
# and error messages quoting file contents or names stay one line without raw control bytes
# (a terminal escape sequence in a detections file was printed as is).
source "$(dirname "$0")/lib.bash"

# no_raw_control FILE: valid UTF-8, no control byte but the final newline, one line.
no_raw_control() {
  python3 - "$1" <<'PY'
import sys
b = open(sys.argv[1], "rb").read()
b.decode("utf-8")
assert b.count(b"\n") == 1 and b.endswith(b"\n"), b
assert not [c for c in b[:-1] if c < 0x20 or c == 0x7f], b
PY
}

"$MCTRACK" simulate --preset rig3 --out "$WORK/sim" --frames 40 --corners exact --no-images \
  --threads 1 >/dev/null 2>&1 || fail "simulate"
bad_name=$WORK/$'det\xff\xfe.jsonl'
cp "$WORK/sim/detections.jsonl" "$bad_name"
"$MCTRACK" recalibrate "$bad_name" --out "$WORK/cal" >/dev/null 2>"$WORK/recal.err" ||
  fail "recalibrate with a non-UTF-8 file name: $(tail -c 300 "$WORK/recal.err")"
python3 - "$WORK/cal/summary.json" <<'PY' || fail "summary.json"
import json, sys
j = json.load(open(sys.argv[1], encoding="utf-8"))
assert j["input"].endswith("det\ufffd\ufffd.jsonl"), j["input"]
PY
echo "ok: non-UTF-8 input name: summary.json written, the name with U+FFFD"

# A control sequence inside a detections file, and a newline in a file name, in an error.
{
  printf '%s\n' '{"format":"mctrack-detections","version":1,"dictionary":"\u001b[2J\u001b]0;x\u0007","marker_size":0.04,"cameras":[]}'
} >"$WORK/esc.jsonl"
"$MCTRACK" recalibrate "$WORK/esc.jsonl" --out "$WORK/c2" >/dev/null 2>"$WORK/esc.err" &&
  fail "esc.jsonl accepted"
no_raw_control "$WORK/esc.err" || fail "raw control bytes in: $(od -c "$WORK/esc.err" | head)"
grep -qF 'unknown dictionary "\x1b[2J\x1b]0;x\x07"' "$WORK/esc.err" || fail "$(cat "$WORK/esc.err")"
"$MCTRACK" recalibrate "$WORK/"$'new\nline\x1b[31m.jsonl' --out "$WORK/c3" >/dev/null \
  2>"$WORK/nl.err" && fail "missing file accepted"
no_raw_control "$WORK/nl.err" || fail "raw control bytes in: $(od -c "$WORK/nl.err" | head)"
echo "ok: errors quoting file contents and names are one escaped line: $(cat "$WORK/nl.err")"
