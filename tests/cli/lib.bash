# Shared helpers of the CLI end-to-end tests: $1 = mctrack binary, $2 = source dir.
set -euo pipefail
# With pipefail, `PROGRAM | grep -q X` fails at random when grep exits at the match and PROGRAM
# writes again (SIGPIPE): use `PROGRAM | grep X >/dev/null`. `printf '%s' "$V" | grep -q` too:
# a write of more than 4 KiB (PIPE_BUF) reaches the pipe in parts, and grep can match and exit
# before the last (cli.package, a 6 KiB listing: 4 of 3000 such greps failed); grep a shell
# value with `in_text "$V" GREP_ARGS...` instead (a here-string, no pipe).
MCTRACK=$1
SRC=$2
# MCT_WORK_PARENT: where the work dir goes (default /tmp; long benchmarks keep theirs elsewhere).
WORK=$(mktemp -d "${MCT_WORK_PARENT:-/tmp}/mctrack-cli.XXXXXX")
trap '[ -n "${KEEP_WORK:-}" ] || rm -rf "$WORK"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
# in_text VALUE GREP_ARGS...: grep VALUE (a shell string) without a pipe (see above).
in_text() {
  local text=$1
  shift
  grep "$@" <<<"$text"
}
# expect_fail "substring" cmd... : the command must exit non-zero with substring on stderr.
expect_fail() {
  local want=$1; shift
  local err rc=0
  err=$("$@" 2>&1 >/dev/null) || rc=$?
  [ "$rc" -ne 0 ] || fail "expected failure: $*"
  # Progress lines may come first; the reason is the last line, one line, naming the command.
  local last
  last=$(printf '%s\n' "$err" | tail -n 1)
  printf '%s' "$last" | grep -qF -- "$want" || fail "last stderr line of '$*' lacks '$want': $err"
  printf '%s' "$last" | grep -qE -- '^mctrack [a-z -]+: error: ' || fail "unclear error: $last"
  echo "ok (exit $rc): $last"
}
# check_json FILE 'python expression over j' message
check_json() {
  python3 - "$1" "$2" "$3" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
ok = eval(sys.argv[2], {"j": j})
print(("ok: " if ok else "FAIL: ") + sys.argv[3], {k: j[k] for k in j if not isinstance(j[k], (list, dict))})
sys.exit(0 if ok else 1)
PY
}
# lcm_venv: a venv with the PyPI lcm 1.5.3 package (the second, independent LCM implementation),
# cached in the build dir; sets PY. .mct-ready is written only after a complete install.
lcm_venv() {
  local venv=${MCT_BUILD_DIR:?}/lcmtypes/pyvenv
  # Several tests may need it at once (ctest -j): one makes it, under a lock, the others wait.
  (
    flock 9
    if [ ! -f "$venv/.mct-ready" ]; then
      rm -rf "$venv"
      python3 -m venv "$venv" || exit 1
      timeout 300 "$venv/bin/python" -m pip install --disable-pip-version-check -q lcm==1.5.3 ||
        exit 1
      touch "$venv/.mct-ready"
    fi
  ) 9>"${venv}.lock" || fail "could not make the venv $venv (python3 -m venv / pip install lcm==1.5.3; is PyPI reachable?)"
  "$venv/bin/python" -c 'import importlib.metadata as m, sys; sys.exit(m.version("lcm") != "1.5.3")' \
    || fail "venv $venv does not hold lcm 1.5.3"
  PY=$venv/bin/python
}
# daemon_lcm_python: D = the built mctrackd, GEN = its generated Python LCM types, PY = the venv's
# python with PyPI lcm (a second LCM implementation to subscribe with).
daemon_lcm_python() {
  D=${MCT_BUILD_DIR:?}/daemon/mctrackd
  GEN=$MCT_BUILD_DIR/lcmtypes/python
  [ -x "$D" ] || fail "mctrackd not built: $D"
  [ -f "$GEN/mctrack/__init__.py" ] || fail "generated python types missing: $GEN"
  lcm_venv
}
# daemon_rig3: D = the built mctrackd, $WORK/s = a simulated rig3 recording (no images), CAL = a
# copy of its ground-truth calibration for the daemon to use.
daemon_rig3() {
  D=${MCT_BUILD_DIR:?}/daemon/mctrackd
  [ -x "$D" ] || fail "mctrackd not built: $D"
  "$MCTRACK" simulate --preset rig3 --seed 1 --frames 30 --no-images --corners exact --out "$WORK/s" >/dev/null
  CAL=$WORK/calibration.yaml
  cp "$WORK/s/gt/calibration.yaml" "$CAL"
}
# replay_config SIM_DIR > FILE: mctrackd config replaying SIM_DIR/images (cameras cam0..cam2) as
# fast as possible with SIM_DIR's ground-truth calibration.
replay_config() {
  echo "calibration: $1/gt/calibration.yaml"
  echo "cameras:"
  for c in cam0 cam1 cam2; do
    echo "  - {id: $c, backend: replay, params: {path: $1/images, fps: 30, realtime: false}}"
  done
}
