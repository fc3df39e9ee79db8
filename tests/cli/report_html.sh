# mctrack report --html: bad inputs give one-line errors, then the page is loaded in a real
# browser (Debian's chromium, headless, no network) and checked: no script error on the console,
# every plot listed by the page, and each plot's pixels in the screenshot. The screenshot is kept
# as an artefact: $MCT_BUILD_DIR/tests/report_html/report.png. A page with a planted script error
# must fail the same check (so the check can fail).
source "$(dirname "$0")/lib.bash"
CHECK=${MCT_BUILD_DIR:?}/tests/mct_png_regions
[ -x "$CHECK" ] || fail "not built: $CHECK"
command -v chromium >/dev/null || fail "chromium is not installed (tools/setup installs it)"
ART=$MCT_BUILD_DIR/tests/report_html
mkdir -p "$ART"

# Two sessions of the rig (exact corners + 0.2 px noise: no rendering), the second recalibrated
# over the first with --overwrite, so that cal.prev is the previous calibration.
for seed in 1 2; do
  "$MCTRACK" simulate --preset rig3 --seed $seed --frames 40 --corners exact --no-images \
    --out "$WORK/s$seed" >/dev/null 2>&1
done
"$MCTRACK" recalibrate "$WORK/s1/detections.jsonl" --out "$WORK/cal" >/dev/null 2>&1
"$MCTRACK" recalibrate "$WORK/s2/detections.jsonl" --out "$WORK/cal" --overwrite >/dev/null 2>&1
[ -f "$WORK/cal.prev/calibration.yaml" ] || fail "no cal.prev"
# A certificate as the accuracy issue plans it (any fields: the page shows whatever it holds).
python3 - "$WORK/cal/summary.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
j["certificate"] = {"verdict": "suspect", "reasons": ["cam2: held-out RMS 2.3x its fit RMS"],
                    "noise_px": 0.21, "held_out": [{"camera": "cam0", "fit_rms_px": 0.2,
                                                    "held_out_rms_px": 0.25}]}
json.dump(j, open(sys.argv[1], "w"), indent=2)
PY

# Bad input: a clear one-line error, no page written.
R="$MCTRACK report"
expect_fail "nothing to report" $R "$WORK/cal"
expect_fail "apply to --html" $R "$WORK/cal" --truth "$WORK/s2/gt" --session "$WORK/s2"
expect_fail "nosuch/calibration.yaml" $R "$WORK/nosuch" --html "$WORK/x.html"
mkdir -p "$WORK/nosummary" && cp "$WORK/cal/calibration.yaml" "$WORK/cal/trajectory.csv" "$WORK/nosummary/"
expect_fail "nosummary/summary.json" $R "$WORK/nosummary" --html "$WORK/x.html"
echo '{"format": "something-else"}' > "$WORK/nosummary/summary.json"
expect_fail "not a recalibration summary" $R "$WORK/nosummary" --html "$WORK/x.html"
echo '{"format": ' > "$WORK/nosummary/summary.json"
expect_fail "not valid JSON" $R "$WORK/nosummary" --html "$WORK/x.html"
expect_fail "nosuch.jsonl" $R "$WORK/cal" --session "$WORK/nosuch.jsonl" --html "$WORK/x.html"
expect_fail "without detections.jsonl" $R "$WORK/cal" --session "$WORK/cal" --html "$WORK/x.html"
expect_fail "--previous" $R "$WORK/cal" --previous "$WORK/nosuch" --html "$WORK/x.html"
mkfifo "$WORK/fifo.jsonl"
expect_fail "not a regular file" $R "$WORK/cal" --session "$WORK/fifo.jsonl" --html "$WORK/x.html"
[ ! -e "$WORK/x.html" ] || fail "a page was written despite the errors"
# An existing page is kept unless --overwrite, which keeps the previous one as .prev.
echo old > "$WORK/r.html"
expect_fail "--overwrite" $R "$WORK/cal" --session "$WORK/s2" --html "$WORK/r.html"
[ "$(cat "$WORK/r.html")" = old ] || fail "r.html was touched"
$R "$WORK/cal" --session "$WORK/s2" --truth "$WORK/s2/gt" --html "$WORK/r.html" --overwrite \
  > "$WORK/text.txt" 2> "$WORK/err.txt" || fail "report --html: $(cat "$WORK/err.txt")"
[ "$(cat "$WORK/r.html.prev")" = old ] || fail "no r.html.prev"
grep -q "^cameras 3: translation" "$WORK/text.txt" || fail "the --truth text report is gone"
grep -q "compared with $WORK/cal.prev/calibration.yaml" "$WORK/err.txt" || fail "cal.prev not used"
! grep -qE 'https?://' "$WORK/r.html" || fail "the page refers to the network"
cp "$WORK/r.html" "$ART/report.html"

# Several objects (tools3: three tools, listed, each certified): the page must show
# every one, not the first: each object's markers in the 3D view (its colour in the pixels), its
# certificate's verdict, its accuracy against the truth.
"$MCTRACK" simulate --preset tools3 --seed 5 --frames 240 --corners exact --corner-noise 0.2 \
  --no-images --out "$WORK/t3" >/dev/null 2>&1
"$MCTRACK" recalibrate "$WORK/t3/detections.jsonl" --no-held-out --out "$WORK/multi" \
  --objects "tool1:0-7,tool2:10-17,tool3:20-27" >/dev/null 2>&1 ||
  fail "tools3 recalibration"
$R "$WORK/multi" --session "$WORK/t3" --truth "$WORK/t3/gt" --html "$WORK/multi.html" >/dev/null 2>&1 ||
  fail "report --html with several objects"

# load_page HTML NAME [HEIGHT]: headless chromium in a network namespace, its own profile; the
# screenshot (1280 x HEIGHT, default 4200: the whole page), its console log and the page's status
# go to $ART/NAME.png, $ART/NAME.chromium.log, $WORK/NAME.status.json.
load_page() {
  local png=$ART/$2.png log=$ART/$2.chromium.log
  rm -f "$png" "$WORK/$2.status.json"
  timeout 60 unshare -n chromium --headless --no-sandbox --disable-gpu --no-first-run \
    --user-data-dir="$WORK/profile-$2" --force-device-scale-factor=1 --hide-scrollbars \
    --enable-logging=stderr --v=0 --window-size=1280,${3:-4200} --screenshot="$png" "file://$1" \
    > /dev/null 2> "$log" || true
  python3 - "$log" "$WORK/$2.status.json" <<'PY'
import sys
for line in open(sys.argv[1], errors="replace"):
    if "MCT-REPORT-STATUS " in line:
        s = line.split("MCT-REPORT-STATUS ", 1)[1]
        open(sys.argv[2], "w").write(s[:s.rindex('", source:')])
        break
PY
}

# check_page NAME: 0 only if the page logged no script error, its status is ok, every plot
# expected for the 3 cameras is listed and the screenshot holds each plot's colours.
check_page() {
  local png=$ART/$1.png log=$ART/$1.chromium.log st=$WORK/$1.status.json
  [ -s "$png" ] || { echo "no screenshot: $(tail -n 3 "$log")"; return 1; }
  [ -s "$st" ] || { echo "the page logged no status (script broken?)"; return 1; }
  if grep -E 'CONSOLE.*(Uncaught|Error)' "$log" | grep -v MCT-REPORT-STATUS; then
    echo "script error on the console"; return 1
  fi
  python3 - "$st" <<'PY' || return 1
import json, sys
s = json.load(open(sys.argv[1]))
want = {"view3d", "covisibility", "trajectory", "moved", "certificate", "verdict",
        "certificate-object"}
want |= {f"{k}:cam{i}" for k in ("histogram", "map") for i in range(3)}
got = {p["name"] for p in s["panels"]}
print(f"page status {s['state']}, {len(got)} plots, errors: {s['errors']}")
ok = s["state"] == "ok" and not s["errors"] and want <= got
if not want <= got: print("plots not drawn:", sorted(want - got))
sys.exit(0 if ok else 1)
PY
  "$CHECK" "$png" "$st"
}

# A copy with planted errors (a plot that throws, an uncaught error) must fail the same check.
# It also drags the mouse over the 3D view and turns the wheel once loaded: that view must then
# differ from the first page's (it rotates), the plots above the planted error must not.
sed -e 's/^function drawCovisibility(d) {$/&\n  throw new Error("planted");/' \
  "$WORK/r.html" > "$WORK/broken.html"
cat >> "$WORK/broken.html" <<'EOF'
<script>
window.addEventListener('load', () => {
  const c = document.getElementById('view3d'), r = c.getBoundingClientRect();
  const at = (dx, dy) => ({ bubbles: true, pointerId: 1, clientX: r.left + dx, clientY: r.top + dy });
  c.dispatchEvent(new PointerEvent('pointerdown', at(100, 100)));
  c.dispatchEvent(new PointerEvent('pointermove', at(260, 160)));
  c.dispatchEvent(new PointerEvent('pointerup', at(260, 160)));
  c.dispatchEvent(new WheelEvent('wheel', { bubbles: true, cancelable: true, deltaY: -200 }));
});
nosuchfunction();
</script>
EOF
grep -q planted "$WORK/broken.html" || fail "could not plant the error"
t0=$(date +%s.%N)
load_page "$WORK/r.html" report &
load_page "$WORK/broken.html" broken 1400 &  # only its top (3D view, histograms) is compared
load_page "$WORK/multi.html" multi 6800 &
wait
echo "three pages in the browser at once: $(python3 -c "import time; print(round(time.time() - $t0, 1))") s"
check_page report || fail "the report page did not draw (artefacts in $ART)"
if check_page broken; then fail "a broken page passed the check"; fi
[ -s "$WORK/multi.status.json" ] || fail "the several-object page logged no status"
check_json "$WORK/multi.status.json" '(j["state"] == "ok" and not j["errors"] and
  {"object:tool1", "object:tool2", "object:tool3", "view3d", "trajectory"} <= {p["name"] for p in j["panels"]}
  and len([p for p in j["panels"] if p["name"] == "view3d"][0]["colours"]) == 5 + 3)' \
  "several objects: every object drawn (5 camera + 3 object colours in the 3D view)"
[ "$(grep -o '{"object":"tool[123]","accuracy":{"cameras":5,' "$WORK/multi.html" | sort -u | wc -l)" = 3 ] ||
  fail "the page lacks an object's accuracy against the truth"
"$CHECK" "$ART/multi.png" "$WORK/multi.status.json" | grep -E "view3d|object:|FAIL" ||
  fail "the several-object page did not draw (artefacts in $ART)"
"$CHECK" "$ART/multi.png" "$WORK/multi.status.json" > /dev/null || fail "several objects: pixel check"
grep -q 'Uncaught ReferenceError: nosuchfunction' "$ART/broken.chromium.log" ||
  fail "the console log does not show the planted error"
check_json "$WORK/broken.status.json" \
  '(j["state"] == "error" and any("planted" in e for e in j["errors"]) and
    "covisibility" not in [p["name"] for p in j["panels"]])' "the page reports the plot that threw"
# view3d moved, histogram:cam0 did not (boxes from the first page's status).
box() { python3 -c "import json,sys; p=[p for p in json.load(open(sys.argv[1]))['panels'] if p['name']==sys.argv[2]][0]; print(*(int(p[k]) for k in 'xywh'))" "$WORK/report.status.json" "$1"; }
moved=$("$CHECK" --diff "$ART/report.png" "$ART/broken.png" $(box view3d))
still=$("$CHECK" --diff "$ART/report.png" "$ART/broken.png" $(box histogram:cam0))
echo "after the drag: view3d $moved, histogram:cam0 $still"
[ "${moved%% *}" -gt 2000 ] || fail "the 3D view did not rotate: $moved"
[ "${still%% *}" -eq 0 ] || fail "a plot changed that should not: $still"
# The pixel check itself fails on a colour the plot did not paint.
python3 - "$WORK/report.status.json" "$WORK/wrong.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
s["panels"][0]["colours"] = [{"colour": "#010203", "min": 30}]
json.dump(s, open(sys.argv[2], "w"))
PY
if "$CHECK" "$ART/report.png" "$WORK/wrong.json" > /dev/null; then fail "pixel check passed a missing colour"; fi
echo PASS
