# mctrack import caliscope on hostile or broken recordings: each one a clear one-line error
# naming the file, never a crash (a camera number beyond int was an uncaught std::out_of_range),
# a runaway allocation (a 100000 x 100000 board) or a board that cannot exist (more markers than
# its dictionary holds was accepted). Starts from the real recording's files, as kept in the
# fuzzer's seed corpus (no videos needed: they are read last).
source "$(dirname "$0")/lib.bash"
REC=$SRC/tests/fuzz/corpus/caliscope

# bad NAME FILE SED-EXPR WANT: a copy of the recording with FILE edited must fail with WANT.
bad() {
  local name=$1 file=$2 expr=$3 want=$4 dir=$WORK/$1
  mkdir -p "$dir"
  cp "$REC/camera_array.toml" "$REC/charuco.toml" "$REC/timestamps.csv" "$dir/"
  chmod u+w "$dir"/*
  sed -i "$expr" "$dir/$file"
  # 2 GB of address space and 60 s: a runaway allocation fails instead of swapping the machine.
  local rc=0
  (ulimit -v 2000000; timeout 60 "$MCTRACK" import caliscope "$dir" --out "$WORK/out_$name") \
    >/dev/null 2>"$WORK/$name.err" || rc=$?
  [ "$rc" -eq 1 ] || fail "$name: exit $rc, want 1: $(tail -c 300 "$WORK/$name.err")"
  local last
  last=$(tail -n 1 "$WORK/$name.err")
  [[ $last == "mctrack import caliscope: error: $dir/"* ]] || fail "$name: unclear error: $last"
  [[ $last == *"$want"* ]] || fail "$name: last stderr line lacks '$want': $last"
  echo "ok: $name: $last"
}

bad cam_index camera_array.toml 's/\[cameras.3\]/[cameras.99999999999]/' \
  "camera_array.toml:43: expected [cameras.<number>] with a number below 1000, got '99999999999'"
bad cam_size camera_array.toml '8s/size = \[1280, 720\]/size = [1e300, 720]/' \
  "camera_array.toml:8: 'size' must be two integers in [1, 100000]"
bad board_huge charuco.toml 's/columns = 4/columns = 100000/; s/rows = 5/rows = 100000/' \
  "charuco.toml:1: needs integer 'columns' and 'rows' >= 2, at most 100000 squares"
bad board_dict charuco.toml 's/columns = 4/columns = 20/; s/rows = 5/rows = 21/; s/_1000/_50/' \
  "charuco.toml:1: a 20x21 board has 210 markers, more than the 50 of 'DICT_4X4_50'"
bad square charuco.toml 's/square_size_override_cm = 5.4/square_size_override_cm = 1e300/' \
  "charuco.toml:1: needs 'square_size_override_cm' in (0, 1000]"
bad csv_header timestamps.csv '1d' "timestamps.csv:1: header must be"
# Found by fuzz_caliscope: toml++ 3.3.0 hit __builtin_unreachable (UB) on a Cyrillic letter where
# it looked for whitespace; non-ASCII outside strings and comments is refused first. Non-ASCII
# in comments and strings stays fine: that recording gets as far as its (absent) videos.
bad nonascii camera_array.toml '2s/^/\xd0\x90 /' \
  "camera_array.toml:2: non-ASCII character outside a string or comment"
bad in_strings camera_array.toml '1s/$/ # caméra \xd0\x90 "/; 1a name = "caméra \\" \xd0\x90 # "' \
  "cam_0.mp4"
