#!/usr/bin/env bash
# Runs every libFuzzer harness of a MCT_FUZZ=ON build for a bounded time on a copy of its seed
# corpus: tests/fuzz/run.sh BUILD_DIR SECONDS_EACH. Prints the executions per harness; exits
# non-zero on any crash, sanitizer report (UBSan halts too), leak, timeout (> 10 s for one
# input) or out-of-memory (> 2048 MB), keeping the input that caused it under
# BUILD_DIR/fuzz-run/<name>/ and printing its path.
set -uo pipefail
# Optional further arguments: only these harnesses (e.g. `run.sh build/asan 60 listen`).
[ $# -ge 2 ] || { echo "usage: $0 BUILD_DIR SECONDS_EACH [NAME...]" >&2; exit 2; }
BUILD=$(cd "$1" && pwd) || exit 2
SECONDS_EACH=$2
shift 2
ONLY=" $* "
SRC=$(cd "$(dirname "$0")/../.." && pwd)
OUT=$BUILD/fuzz-run
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1}
shopt -s nullglob
harnesses=("$BUILD"/tests/fuzz/fuzz_*)
[ ${#harnesses[@]} -gt 0 ] || { echo "no fuzz_* in $BUILD/tests/fuzz (MCT_FUZZ=ON, target mct_fuzzers)" >&2; exit 1; }
# Harnesses run side by side, one per core (libFuzzer is single-threaded: each still gets
# SECONDS_EACH of one core); the report is printed in harness order.
JOBS=${MCT_FUZZ_JOBS:-$(nproc)}
run_one() {  # run_one EXE NAME: fuzz into $OUT/NAME, write NAME's report lines to $OUT/NAME.report
  local exe=$1 name=$2 dir=$OUT/$2 rc=0 execs found
  rm -rf "$dir" && mkdir -p "$dir/corpus" "$dir/crashes"
  cp "$SRC/tests/fuzz/corpus/$name"/* "$dir/corpus/"
  (cd "$dir" && "$exe" -max_total_time="$SECONDS_EACH" -rss_limit_mb=2048 -timeout=10 \
     -print_final_stats=1 -artifact_prefix="$dir/crashes/" corpus >"$dir/log" 2>&1) || rc=$?
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$dir/log" | tail -n 1)
  found=("$dir"/crashes/*)
  {
    printf '%-16s %10s executions in %s s, corpus %d -> %d inputs, exit %d\n' "$name" \
      "${execs:-?}" "$SECONDS_EACH" "$(ls "$SRC/tests/fuzz/corpus/$name" | wc -l)" \
      "$(ls "$dir/corpus" | wc -l)" "$rc"
    if [ "$rc" -ne 0 ] || [ ${#found[@]} -gt 0 ]; then
      grep -E '^(==[0-9]+==ERROR|SUMMARY|.*runtime error|ALARM|.*out-of-memory)' "$dir/log" | head -n 5
      for f in "${found[@]}"; do echo "  input kept: $f"; done
      echo "  log: $dir/log"
      echo "FAILED"
    fi
    echo "${execs:-0}"
  } >"$OUT/$name.report"
}
mkdir -p "$OUT"
names=()
for exe in "${harnesses[@]}"; do
  name=${exe##*/fuzz_}
  [ -d "$SRC/tests/fuzz/corpus/$name" ] || continue  # fuzz_listen_corpus: the corpus writer
  [ "$ONLY" = "  " ] || [[ $ONLY == *" $name "* ]] || continue
  while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n || true; done
  run_one "$exe" "$name" &
  names+=("$name")
done
wait
status=0 total=0
for name in "${names[@]}"; do
  report=$OUT/$name.report
  [ -f "$report" ] || { echo "$name: no report"; status=1; continue; }
  head -n -1 "$report" | grep -v '^FAILED$'
  grep -qx FAILED "$report" && status=1
  total=$((total + $(tail -n 1 "$report")))
done
echo "fuzz total: $total executions, $([ $status -eq 0 ] && echo "no crash" || echo "FAILED")"
exit $status
