# mctrack detect's model fit (issue 9 item 2; the default offline with the PSF's shape and
# elongation fitted, --no-model-fit: edge lines, --no-model-psf-shape: one Gaussian,
# --no-model-psf-oriented: a round one, --model-response: the response's exponent too): every
# marker's corners from a
# model of the whole marker fitted to its pixels. On the paper replica at 1.3 m under 1.1 px blur (12-20 px markers,
# where the edge lines' per-edge model of small modules leaves the markers ~0.4 % large): the
# same markers, their sizes against the renderer's exact corners (simulate --corners exact,
# same seed and trajectory) within 0.15 %, and more accurate corners than without it.
source "$(dirname "$0")/lib.bash"
"$MCTRACK" simulate --preset paper-r1.3 --frames 2 --no-images --out "$WORK/p" >/dev/null
grep -q '^  blur_sigma_px: 0.8' "$WORK/p/scene.yaml" || fail "scene.yaml has no blur_sigma_px line"
sed 's/^  blur_sigma_px: .*$/  blur_sigma_px: 1.1/' "$WORK/p/scene.yaml" > "$WORK/b11.yaml"
"$MCTRACK" simulate --scene "$WORK/b11.yaml" --frames 24 --out "$WORK/s" >/dev/null 2>&1
"$MCTRACK" simulate --scene "$WORK/b11.yaml" --frames 24 --corners exact --corner-noise 0 \
  --max-view-angle 90 --out "$WORK/x" >/dev/null 2>&1
DET=(--dictionary DICT_4X4_50 --marker-size 0.04)
"$MCTRACK" detect --help | grep -q -- "--no-model-fit" || fail "--help does not list --no-model-fit"
"$MCTRACK" detect "$WORK/s/images" "${DET[@]}" --no-model-fit --out "$WORK/edge.jsonl" \
  >/dev/null 2>&1 || fail "detect --no-model-fit failed"
"$MCTRACK" detect "$WORK/s/images" "${DET[@]}" --out "$WORK/model.jsonl" >/dev/null 2>&1 ||
  fail "detect failed"
"$MCTRACK" detect "$WORK/s/images" "${DET[@]}" --model-fit --out "$WORK/model2.jsonl" \
  >/dev/null 2>&1 || fail "detect --model-fit failed"
cmp -s "$WORK/model.jsonl" "$WORK/model2.jsonl" || fail "--model-fit is not the default"
"$MCTRACK" detect "$WORK/s/images" "${DET[@]}" --no-model-psf-shape --out "$WORK/gauss.jsonl" \
  >/dev/null 2>&1 || fail "detect --no-model-psf-shape failed"
cmp -s "$WORK/model.jsonl" "$WORK/gauss.jsonl" && fail "--no-model-psf-shape changed nothing"
"$MCTRACK" detect "$WORK/s/images" "${DET[@]}" --no-model-psf-oriented --out "$WORK/round.jsonl" \
  >/dev/null 2>&1 || fail "detect --no-model-psf-oriented failed"
cmp -s "$WORK/model.jsonl" "$WORK/round.jsonl" && fail "--no-model-psf-oriented changed nothing"
"$MCTRACK" detect "$WORK/s/images" "${DET[@]}" --model-response --out "$WORK/response.jsonl" \
  >/dev/null 2>&1 || fail "detect --model-response failed"
cmp -s "$WORK/model.jsonl" "$WORK/response.jsonl" && fail "--model-response changed nothing"
# Another --refinement's corners come as that estimator makes them (no model fit after them).
for r in "" --no-model-fit; do
  "$MCTRACK" detect "$WORK/s/images" "${DET[@]}" --refinement subpix $r --out "$WORK/subpix$r.jsonl" \
    >/dev/null 2>&1 || fail "detect --refinement subpix $r failed"
done
cmp -s "$WORK/subpix.jsonl" "$WORK/subpix--no-model-fit.jsonl" || fail "subpix corners were refined"
cmp -s "$WORK/subpix.jsonl" "$WORK/model.jsonl" && fail "--refinement subpix changed nothing"
# The rescue of candidates OpenCV did not decode is on by default too: --no-rescue finds fewer
# here (1.1 px blur), --rescue-clear (the rescued with clear edge levels only) no more.
"$MCTRACK" detect "$WORK/s/images" "${DET[@]}" --no-model-fit --no-rescue --out "$WORK/plain.jsonl" \
  >/dev/null 2>&1 || fail "detect --no-rescue failed"
"$MCTRACK" detect "$WORK/s/images" "${DET[@]}" --no-model-fit --rescue-clear --out "$WORK/clear.jsonl" \
  >/dev/null 2>&1 || fail "detect --rescue-clear failed"
python3 - "$WORK/plain.jsonl" "$WORK/clear.jsonl" "$WORK/edge.jsonl" <<'PY' || fail "rescue counts"
import json, sys
n = [sum(len(d) for line in list(open(p))[1:] for d in json.loads(line)["cameras"].values())
     for p in sys.argv[1:]]
print("detections: --no-rescue", n[0], "--rescue-clear", n[1], "default", n[2])
assert n[0] < n[2] and n[0] <= n[1] <= n[2]
PY
# Both: refused by the command line's parser (its own message and --help hint).
"$MCTRACK" detect "$WORK/s/images" "${DET[@]}" --model-fit --no-model-fit --out "$WORK/both.jsonl" \
  2> "$WORK/both.err" && fail "--model-fit with --no-model-fit accepted"
grep -q -- "--model-fit excludes --no-model-fit" "$WORK/both.err" || fail "$(cat "$WORK/both.err")"
for flag in --model-psf-shape --model-psf-oriented --model-response; do
  expect_fail "$flag refines the model fit that --no-model-fit turns off" "$MCTRACK" detect \
    "$WORK/s/images" "${DET[@]}" --no-model-fit $flag --out "$WORK/both.jsonl"
done
python3 - "$WORK/x/detections.jsonl" "$WORK/edge.jsonl" "$WORK/model.jsonl" "$WORK/gauss.jsonl" \
  "$WORK/round.jsonl" "$WORK/response.jsonl" <<'PY' || fail "model fit"
import json, math, sys
def load(p):
    out = {}
    for i, line in enumerate(open(p)):
        if i == 0:
            continue
        j = json.loads(line)
        for cam, dets in j["cameras"].items():
            for d in dets:
                out[(j["frame"], cam, d["id"])] = d["corners"]
    return out
truth, edge, model, gauss, round_, response = (load(p) for p in sys.argv[1:])
assert set(edge) == set(model) == set(gauss) == set(round_) == set(response), \
    "the model fit must keep every detection"
def score(dets):
    size, sq, n = 0.0, 0.0, 0
    for k, c in dets.items():
        t = truth.get(k)
        if t is None or max(math.dist(a, b) for a, b in zip(c, t)) > 1.5:
            continue
        side = lambda q: sum(math.dist(q[i], q[(i + 1) % 4]) for i in range(4))
        size += side(c) / side(t) - 1
        sq += sum(math.dist(a, b) ** 2 for a, b in zip(c, t)) / 4
        n += 1
    return 100 * size / n, math.sqrt(sq / n), n
es, er, en = score(edge)
ms, mr, mn = score(model)
gs, gr, gn = score(gauss)
rs, rr, rn = score(round_)
ls, lr, ln = score(response)
print(f"edge lines: {en} markers, size {es:+.3f} %, RMS {er:.3f} px; model fit: {mn}, "
      f"{ms:+.3f} %, RMS {mr:.3f} px; one Gaussian: {gn}, {gs:+.3f} %, RMS {gr:.3f} px; "
      f"round: {rn}, {rs:+.3f} %, RMS {rr:.3f} px; response: {ln}, {ls:+.3f} %, RMS {lr:.3f} px")
assert mn >= 30 and mn == en == gn == rn == ln, "markers matched to the truth"
for s, r, what in ((ms, mr, "model fit"), (gs, gr, "one Gaussian"), (rs, rr, "round"),
                   (ls, lr, "response")):
    assert abs(s) <= 0.15, f"{what}: marker size more than 0.15 % off"
    assert r < er, f"{what}: corners not more accurate than the edge lines'"
PY
# recalibrate fits it for an image folder by default (the same corners as detect's: same
# calibration as from its detections; the preset's 0.8 px blur, as 24 frame sets at 1.1 px join
# too few cameras), not with --no-model-fit, and refuses both flags for a detections file, whose
# corners are made already.
"$MCTRACK" simulate --preset paper-r1.3 --frames 24 --out "$WORK/p24" >/dev/null 2>&1
"$MCTRACK" detect "$WORK/p24/images" "${DET[@]}" --out "$WORK/p24.jsonl" >/dev/null 2>&1
rc=0; "$MCTRACK" recalibrate "$WORK/p24/images" "${DET[@]}" --out "$WORK/cal_dir" \
  >/dev/null 2>&1 || rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "recalibrate --model-fit on a folder: exit $rc"
rc=0; "$MCTRACK" recalibrate "$WORK/p24.jsonl" --out "$WORK/cal_file" >/dev/null 2>&1 || rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "recalibrate model.jsonl: exit $rc"
cmp -s "$WORK/cal_dir/calibration.yaml" "$WORK/cal_file/calibration.yaml" ||
  fail "recalibrate on the folder differs from detect then recalibrate"
rc=0; "$MCTRACK" recalibrate "$WORK/p24/images" "${DET[@]}" --no-model-fit --out "$WORK/cal_edge" \
  >/dev/null 2>&1 || rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "recalibrate --no-model-fit on a folder: exit $rc"
cmp -s "$WORK/cal_dir/calibration.yaml" "$WORK/cal_edge/calibration.yaml" &&
  fail "recalibrate --no-model-fit gave the model fit's calibration"
for flag in --model-fit --no-model-fit; do
  expect_fail "apply to an image folder" "$MCTRACK" recalibrate "$WORK/model.jsonl" \
    $flag --out "$WORK/cal_refused"
  [ -e "$WORK/cal_refused" ] && fail "a refused recalibration wrote its output"
done
echo PASS
