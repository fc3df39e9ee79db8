# mctrack markers: the command line (errors, help, the snippet, --overwrite). The sheets' scale
# is measured in tests/test_tools_sheet.cc (rasterised by pdftoppm and rsvg-convert).
source "$(dirname "$0")/lib.bash"
out=$("$MCTRACK" markers --dictionary DICT_4X4_50 --ids 0-11 --size 40mm --out "$WORK/sheet.pdf")
echo "$out"
grep -qF '12 markers (DICT_4X4_50, black square 40 mm' <<<"$out" || fail "summary: $out"
grep -qF '"marker_sizes": {"0": 0.04, "1": 0.04,' <<<"$out" || fail "snippet: $out"
grep -qF -- '--dictionary DICT_4X4_50 --marker-size 0.04' <<<"$out" || fail "flags: $out"
grep -qE '^Page size: +595.276 x 841.89 pts \(A4\)' <<<"$(pdfinfo "$WORK/sheet.pdf")" ||
  fail "sheet.pdf is not one A4 page: $(pdfinfo "$WORK/sheet.pdf")"
# The snippet is what the tools take: its flags given to mctrack detect give a detections header
# with the snippet's "dictionary" and "marker_sizes".
"$MCTRACK" simulate --preset rig3 --frames 2 --out "$WORK/sim" >/dev/null
flags=$(grep -E '^--dictionary ' <<<"$out")
sizes=$(grep -E '^--marker-sizes ' <<<"$out")
# shellcheck disable=SC2086 # the flags are words
"$MCTRACK" detect "$WORK/sim/images" $flags $sizes --out "$WORK/det.jsonl" >/dev/null
python3 - "$WORK/det.jsonl" "$(grep -E '^"dictionary"' <<<"$out")" <<'PY' || fail "snippet and header differ"
import json, sys
header = json.loads(open(sys.argv[1]).readline())
snippet = json.loads("{" + sys.argv[2] + "}")
got = {"dictionary": header["dictionary"], "marker_sizes": header["marker_sizes"]}
print("header:", got)
sys.exit(0 if got == snippet else 1)
PY
# Many ids: several PDF pages (pdfinfo is poppler's, another reader than ours).
many=$("$MCTRACK" markers --dictionary APRILTAG_36h11 --ids 0-99 --size 3cm --paper letter \
  --out "$WORK/many.pdf")
grep -qE 'on [2-9] pages' <<<"$many" || fail "100 markers on one page? $many"
pages=$(pdfinfo "$WORK/many.pdf" | awk '/^Pages:/ {print $2}')
size=$(pdfinfo "$WORK/many.pdf" | awk '/^Page size:/ {print $3 "x" $5}')
[ "$pages" -ge 2 ] || fail "many.pdf has $pages pages"
[ "$size" = "612x792" ] || fail "Letter is 612 x 792 pt, many.pdf is $size"
"$MCTRACK" markers --dictionary 5X5_100 --ids 0-3 --size 0.05m --out "$WORK/s.svg" >/dev/null
grep -qE 'width="595\.2755[0-9]*pt" height="841\.8897[0-9]*pt"' "$WORK/s.svg" || fail "svg size: $(head -3 "$WORK/s.svg")"
# Errors: one line saying what is wrong, nothing written.
expect_fail "unknown dictionary 'DICT_9X9_1'" "$MCTRACK" markers --dictionary DICT_9X9_1 --ids 0 --size 40mm --out "$WORK/x.pdf"
expect_fail "id 50 is not in DICT_4X4_50 (ids 0-49)" "$MCTRACK" markers --dictionary 4X4_50 --ids 45-50 --size 40mm --out "$WORK/x.pdf"
expect_fail "no unit" "$MCTRACK" markers --dictionary 4X4_50 --ids 0 --size 40 --out "$WORK/x.pdf"
expect_fail "unknown unit 'in'" "$MCTRACK" markers --dictionary 4X4_50 --ids 0 --size 2in --out "$WORK/x.pdf"
expect_fail "0 fit" "$MCTRACK" markers --dictionary 4X4_50 --ids 0 --size 25cm --out "$WORK/x.pdf"
expect_fail "largest that fits is" "$MCTRACK" markers --dictionary 4X4_50 --ids 0 --size 25cm --out "$WORK/x.pdf"
expect_fail "runs backwards" "$MCTRACK" markers --dictionary 4X4_50 --ids 5-1 --size 4cm --out "$WORK/x.pdf"
expect_fail "write a .pdf" "$MCTRACK" markers --dictionary 4X4_50 --ids 0-49 --size 4cm --out "$WORK/x.svg"
expect_fail ".pdf or .svg" "$MCTRACK" markers --dictionary 4X4_50 --ids 0 --size 4cm --out "$WORK/x.png"
expect_fail "a4 or letter" "$MCTRACK" markers --dictionary 4X4_50 --ids 0 --size 4cm --paper a3 --out "$WORK/x.pdf"
[ ! -e "$WORK/x.pdf" ] && [ ! -e "$WORK/x.svg" ] || fail "a failed run wrote a file"
# A run refused for its output touches neither the old sheet nor its backup.
cp "$WORK/s.svg" "$WORK/s0.svg"
expect_fail "write a .pdf" "$MCTRACK" markers --dictionary 4X4_50 --ids 0-49 --size 4cm --out "$WORK/s.svg" --overwrite
cmp -s "$WORK/s.svg" "$WORK/s0.svg" && [ ! -e "$WORK/s.svg.prev" ] || fail "a refused run touched s.svg"
# An existing sheet is kept unless --overwrite (then it is the .prev).
expect_fail "--overwrite" "$MCTRACK" markers --dictionary 4X4_50 --ids 0 --size 4cm --out "$WORK/sheet.pdf"
cp "$WORK/sheet.pdf" "$WORK/first.pdf"
"$MCTRACK" markers --dictionary 4X4_50 --ids 0 --size 4cm --out "$WORK/sheet.pdf" --overwrite >/dev/null
cmp -s "$WORK/first.pdf" "$WORK/sheet.pdf.prev" || fail "sheet.pdf.prev is not the previous sheet"
[ -z "$(ls -A "$WORK" | grep tmp-)" ] || fail "temp files left: $(ls -A "$WORK")"
# --help explains the options; a missing one is a usage error (exit 2).
help=$("$MCTRACK" markers --help)
for w in --dictionary --ids --size --paper --out --quiet-zone "scale bar" "cut lines"; do
  grep -qF -- "$w" <<<"$help" || fail "--help lacks '$w'"
done
rc=0; "$MCTRACK" markers --ids 0 --size 4cm --out "$WORK/y.pdf" 2>/dev/null || rc=$?
[ $rc -eq 2 ] || fail "missing --dictionary: exit $rc"
echo PASS
