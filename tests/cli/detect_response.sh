# mctrack detect --response-gamma (issue 9 item 2): a camera tone curve estimated per camera from
# its markers and the images linearised before detection, written to the detections header; a
# linear camera is kept linear (no key); given values and bad ones.
source "$(dirname "$0")/lib.bash"
"$MCTRACK" simulate --preset paper-r0.9 --frames 2 --no-images --out "$WORK/p" >/dev/null
grep -q '^  gamma: 1$' "$WORK/p/scene.yaml" || fail "scene.yaml has no 'gamma: 1' line"
sed 's/^  gamma: 1$/  gamma: 2.2/' "$WORK/p/scene.yaml" > "$WORK/g22.yaml"
"$MCTRACK" simulate --scene "$WORK/g22.yaml" --frames 16 --out "$WORK/g" >/dev/null 2>&1
# One Gaussian in the model fit (half its cost): the response, not the PSF, is tested here.
DET=(--dictionary DICT_4X4_50 --marker-size 0.04 --no-model-psf-shape)
"$MCTRACK" detect "$WORK/g/images" "${DET[@]}" --out "$WORK/lin.jsonl" >/dev/null 2>&1
"$MCTRACK" detect "$WORK/g/images" "${DET[@]}" --response-gamma auto --out "$WORK/auto.jsonl" \
  > "$WORK/auto.txt" 2>/dev/null
cat "$WORK/auto.txt"
python3 - "$WORK/lin.jsonl" "$WORK/auto.jsonl" <<'PY' || fail "auto response"
import json, sys
def load(p):
    lines = open(p).read().splitlines()
    return json.loads(lines[0]), sum(len(v) for l in lines[1:] for v in json.loads(l)["cameras"].values())
h_lin, n_lin = load(sys.argv[1])
h, n = load(sys.argv[2])
assert all("response_gamma" not in c for c in h_lin["cameras"]), "linear detect wrote a response"
g = [c["response_gamma"] for c in h["cameras"] if "response_gamma" in c]
print("estimated", g, "detections", n_lin, "->", n)
assert len(g) >= 4, "fewer than 4 of 5 cameras estimated"
assert all(abs(x / 2.2 - 1) < 0.05 for x in g), "an estimate more than 5 % from the render's 2.2"
assert n > n_lin, "linearised images must give more detections than the recorded ones"
PY
# A given response is written as given.
"$MCTRACK" detect "$WORK/g/images" "${DET[@]}" --response-gamma 2.2 --out "$WORK/given.jsonl" >/dev/null 2>&1
head -1 "$WORK/given.jsonl" | python3 -c '
import json, sys; h = json.loads(sys.stdin.readline())
sys.exit(0 if [c.get("response_gamma") for c in h["cameras"]] == [2.2] * 5 else 1)' \
  || fail "--response-gamma 2.2 not written per camera"
# recalibrate carries each camera's response into calibration.yaml (mctrackd's corner estimator
# takes it from there); from an image folder it takes the same option; a detections file says
# its own, so the option is refused there. Exit 0 or 3 (a certificate `failed` on 16 frame sets
# still writes its outputs).
rc=0; "$MCTRACK" recalibrate "$WORK/auto.jsonl" --out "$WORK/cal_auto" >/dev/null 2>&1 || rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "recalibrate auto.jsonl: exit $rc"
rc=0; "$MCTRACK" recalibrate "$WORK/g/images" "${DET[@]}" --response-gamma 2.2 --out "$WORK/cal_given" \
  > "$WORK/cal_given.txt" 2>&1 || rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "recalibrate --response-gamma 2.2: exit $rc: $(tail -3 "$WORK/cal_given.txt")"
python3 - "$WORK/auto.jsonl" "$WORK/cal_auto/calibration.yaml" "$WORK/cal_given/calibration.yaml" <<'PY' || fail "response in calibration.yaml"
import json, sys, yaml
h = json.loads(open(sys.argv[1]).readline())
want = {c["id"]: c.get("response_gamma", 1.0) for c in h["cameras"]}
got = {c["id"]: c.get("response_gamma", 1.0) for c in yaml.safe_load(open(sys.argv[2]))["cameras"]}
print("header", want, "calibration", got)
assert got and all(got[k] == want[k] for k in got), "calibration's response differs from the header's"
assert any(v != 1.0 for v in got.values()), "no estimated response reached the calibration"
given = yaml.safe_load(open(sys.argv[3]))["cameras"]
assert given and all(c.get("response_gamma") == 2.2 for c in given), given
PY
expect_fail "applies to an image folder" "$MCTRACK" recalibrate "$WORK/auto.jsonl" --response-gamma 2.2 --out "$WORK/x"
expect_fail "--response-gamma" "$MCTRACK" recalibrate "$WORK/g/images" "${DET[@]}" --response-gamma 0.1 --out "$WORK/x"
# A linear camera stays linear: no key, the same detections as without the option.
"$MCTRACK" simulate --preset paper-r0.9 --frames 16 --out "$WORK/l" >/dev/null 2>&1
"$MCTRACK" detect "$WORK/l/images" "${DET[@]}" --response-gamma auto --out "$WORK/l_auto.jsonl" >/dev/null 2>&1
"$MCTRACK" detect "$WORK/l/images" "${DET[@]}" --out "$WORK/l_lin.jsonl" >/dev/null 2>&1
cmp "$WORK/l_auto.jsonl" "$WORK/l_lin.jsonl" || fail "auto changed a linear camera's detections"
expect_fail "--response-gamma" "$MCTRACK" detect "$WORK/g/images" "${DET[@]}" --response-gamma 9 --out "$WORK/x.jsonl"
expect_fail "--response-gamma" "$MCTRACK" detect "$WORK/g/images" "${DET[@]}" --response-gamma 2.2,1 --out "$WORK/x.jsonl"
expect_fail "--response-gamma" "$MCTRACK" detect "$WORK/g/images" "${DET[@]}" --response-gamma abc --out "$WORK/x.jsonl"
# recalibrate --install of an image folder given no --response-gamma: each camera is detected
# with the installed calibration's response (cal_given's 2.2, cam0's removed: linear), said per
# camera, and written into calibration.yaml: the same observations as recalibrate of `detect
# --response-gamma 1,2.2,2.2,2.2,2.2` (the corners made with the kept values, not only the value
# written). --accept-failed: a certificate on 16 frame sets may say failed.
mkdir "$WORK/etc"
python3 - "$WORK/cal_given/calibration.yaml" "$WORK/etc/calibration.yaml" <<'PY'
import sys, yaml
cams = [c["id"] for c in yaml.safe_load(open(sys.argv[1]))["cameras"]]
assert cams[0] == "cam0" and len(cams) == 5, cams
text = open(sys.argv[1]).read().split("\n")
out, cam = [], None
for line in text:
    if line.startswith("  - id: "): cam = line.split(": ", 1)[1].strip('"')
    if line == "    response_gamma: 2.2" and cam == "cam0": continue
    out.append(line)
open(sys.argv[2], "w").write("\n".join(out))
PY
printf 'calibration: calibration.yaml\nlcm: {url: "memq://"}\ncameras:\n  - {id: cam0, backend: sim, params: {preset: paper-r0.9}}\n' >"$WORK/etc/mctrackd.yaml"
"$MCTRACK" recalibrate "$WORK/g/images" "${DET[@]}" --install --config "$WORK/etc/mctrackd.yaml" --no-reload \
  --accept-failed --threads 1 --out "$WORK/cal_kept" >"$WORK/kept.txt" 2>&1 || fail "--install, response kept: $(tail -3 "$WORK/kept.txt")"
grep "kept from the installed" "$WORK/kept.txt"
for c in cam1 cam2 cam3 cam4; do
  grep -qx "$c: response gamma 2.2 kept from the installed calibration (its images detected with it)" "$WORK/kept.txt" || fail "no kept line for $c"
done
! grep -q "^cam0: response gamma" "$WORK/kept.txt" || fail "cam0 (linear installed) said kept"
"$MCTRACK" detect "$WORK/g/images" "${DET[@]}" --response-gamma 1,2.2,2.2,2.2,2.2 --out "$WORK/mixed.jsonl" >/dev/null 2>&1
rc=0; "$MCTRACK" recalibrate "$WORK/mixed.jsonl" --threads 1 --out "$WORK/cal_mixed" >/dev/null 2>&1 || rc=$?
[ $rc -eq 0 ] || [ $rc -eq 3 ] || fail "recalibrate mixed.jsonl: exit $rc"
python3 - "$WORK/cal_kept" "$WORK/cal_mixed" "$WORK/etc/calibration.yaml" <<'PY' || fail "kept responses"
import json, sys, yaml
def resp(p): return {c["id"]: c.get("response_gamma", 1.0) for c in yaml.safe_load(open(p))["cameras"]}
def obs(d): return [(c["id"], c["observations"]) for c in json.load(open(d + "/summary.json"))["cameras"]]
want = {"cam0": 1.0, "cam1": 2.2, "cam2": 2.2, "cam3": 2.2, "cam4": 2.2}
for p in (sys.argv[1] + "/calibration.yaml", sys.argv[2] + "/calibration.yaml", sys.argv[3]):
    assert resp(p) == want, (p, resp(p))
print("observations kept", obs(sys.argv[1]), "detected 1,2.2,...", obs(sys.argv[2]))
assert obs(sys.argv[1]) == obs(sys.argv[2]), "the folder was not detected with the kept responses"
PY
# An explicit --response-gamma wins over the installed one (now cal_kept's; --new-frame: the
# linear corners of these images put the cameras elsewhere, so the frame may not be kept).
rc=0; "$MCTRACK" recalibrate "$WORK/g/images" "${DET[@]}" --response-gamma 1 --install --new-frame --config "$WORK/etc/mctrackd.yaml" \
  --no-reload --accept-failed --threads 1 --out "$WORK/cal_one" >"$WORK/one.txt" 2>&1 || fail "--response-gamma 1 --install: $(tail -3 "$WORK/one.txt")"
! grep -q "kept from the installed" "$WORK/one.txt" && ! grep -q response_gamma "$WORK/cal_one/calibration.yaml" ||
  fail "--response-gamma 1 did not win over the installed response"
echo "ok: --install kept the installed responses for an image folder (detected with them); --response-gamma wins"
echo PASS
