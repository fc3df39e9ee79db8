# Shared helpers of the CLI end-to-end tests: $1 = mctrack binary, $2 = source dir.
set -euo pipefail
MCTRACK=$1
SRC=$2
WORK=$(mktemp -d /tmp/mctrack-cli.XXXXXX)
trap 'rm -rf "$WORK"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
# expect_fail "substring" cmd... : the command must exit non-zero with substring on stderr.
expect_fail() {
  local want=$1; shift
  local err rc=0
  err=$("$@" 2>&1 >/dev/null) || rc=$?
  [ "$rc" -ne 0 ] || fail "expected failure: $*"
  [ "$(printf '%s\n' "$err" | wc -l)" -le 3 ] || fail "error is not short: $err"
  printf '%s' "$err" | grep -qF -- "$want" || fail "stderr of '$*' lacks '$want': $err"
  echo "ok (exit $rc): $err"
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
