# The layer rule (README) checked on the source tree, and shown able to fail: each violation
# class planted in a temporary copy of the tree must make tools/layer_check.py fail, naming the
# file and line.
source "$(dirname "$0")/lib.bash"
CHECK=$SRC/tools/layer_check.py
out=$(python3 "$CHECK" "$SRC") || fail "the source tree breaks the layer rule:
$out"
echo "$out"

COPY=$WORK/copy
mkdir -p "$COPY"
for f in core binder config capture lcmtypes tools daemon CMakeLists.txt; do cp -r "$SRC/$f" "$COPY/"; done
python3 "$CHECK" "$COPY" >/dev/null || fail "the clean copy fails the check"
# plant FILE LINE WANT: with LINE appended to FILE the check must fail naming FILE and WANT.
plant() {
  local file=$1 line=$2 want=$3 rc=0 got
  cp "$COPY/$file" "$WORK/saved"
  printf '%s\n' "$line" >> "$COPY/$file"
  got=$(python3 "$CHECK" "$COPY") || rc=$?
  cp "$WORK/saved" "$COPY/$file"
  [ "$rc" -eq 1 ] || fail "planted '$line' in $file: exit $rc, expected 1: $got"
  in_text "$got" -qE "^$file:[0-9]+: .*$want" ||
    fail "planted '$line' in $file: no '$file:LINE: ...$want' in: $got"
  echo "ok: $(printf '%s\n' "$got" | head -n 1)"
}
# Upward includes, from each layer.
plant core/base/result.h '#include "core/geometry/rigid.h"' 'core/base must not include'
plant core/geometry/rigid.h '#include "config/calibration_io.h"' 'core/geometry must not include'
plant core/markers/detector.h '#include "capture/source/camera_source.h"' 'core/markers must not'
plant core/tracking/tracker.cc '#include "daemon/service.h"' 'core/tracking must not include'
plant core/mapping/mapper.cc '#include "tools/common.h"' 'core/mapping must not include'
plant config/format_util.h '#include "capture/sim/scene.h"' 'config must not include'
plant config/calibration_yaml.cc '#include "daemon/service.h"' 'config must not include'
plant binder/binder.cc '#include "config/calibration_io.h"' 'binder must not include'
plant capture/sim/scene.h '#include "config/calibration_io.h"' 'capture/sim must not include'
plant capture/imageio/image_io.h '#include "core/markers/detector.h"' 'capture/imageio must not'
plant capture/source/replay_source.cc '#include "tools/common.h"' 'capture/source must not'
plant tools/cmd_report.cc '#include "daemon/service.h"' 'tools must not include'
# The narrow exception (TOOLS_MAY_USE): the camera group's header is shared with tools, so it may
# not pull in the rest of the daemon; tools may link the camera group, not the service.
plant daemon/camera_group.h '#include "daemon/service.h"' 'shared with tools'
plant tools/CMakeLists.txt 'target_link_libraries(mctrack PRIVATE mct_daemon_cameras mctrackd)' \
  'must not link mctrackd'
# Sideways between core libraries that do not depend on each other.
plant core/tracking/tracker.h '#include "core/mapping/mapper.h"' 'core/tracking must not include'
# Third-party headers outside the layers that may use them (core: no LCM, YAML, JSON, systemd).
plant core/tracking/tracker.cc '#include <lcm/lcm-cpp.hpp>' 'core/tracking must not include <lcm'
plant core/markers/detector.cc '#include <yaml-cpp/yaml.h>' 'must not include <yaml-cpp'
plant core/geometry/rigid.cc '#include <opencv2/core.hpp>' 'must not include <opencv2'
plant core/evaluation/evaluation.cc '#include <nlohmann/json.hpp>' 'must not include <nlohmann'
plant core/base/clock.cc '#include <systemd/sd-daemon.h>' 'must not include <systemd'
plant capture/source/frame_pool.cc '#include <spdlog/spdlog.h>' 'must not include <spdlog'
# Allowed by the layer rule but not linked: the file's target must link the included header's
# target (what per-target include paths would enforce).
plant config/format_util.cc '#include "core/mapping/mapper.h"' 'but mct_config does not link mct_mapping'
plant capture/source/replay_source.cc '#include "core/tracking/tracker.h"' \
  'but mct_capture does not link mct_tracking'
# Upward links.
plant core/markers/CMakeLists.txt 'target_link_libraries(mct_markers PRIVATE mct_config)' \
  'mct_markers \(core/markers\) must not link mct_config'
plant core/geometry/CMakeLists.txt 'target_link_libraries(mct_geometry PUBLIC mct_lcmtypes)' \
  'must not link mct_lcmtypes'
plant capture/sim/CMakeLists.txt 'target_link_libraries(mct_sim PRIVATE mct_config)' \
  'mct_sim \(capture/sim\) must not link mct_config'
plant config/CMakeLists.txt 'target_link_libraries(mct_config PRIVATE
  mct_capture)' 'must not link mct_capture'
plant tools/CMakeLists.txt 'target_link_libraries(mctrack PRIVATE mctrackd)' 'must not link mctrackd'
# A new folder outside the table: a library under core/, a folder the build adds.
mkdir "$COPY/core/extra" && echo '#include "daemon/service.h"' > "$COPY/core/extra/x.cc"
got=$(python3 "$CHECK" "$COPY") && fail "core/extra (not in the table) passed"
in_text "$got" -q "^core/extra: folder core/extra is not in the layer table" ||
  fail "core/extra not named: $got"
rm -r "$COPY/core/extra"
plant CMakeLists.txt 'add_subdirectory(plugins)' 'folder plugins is not in the layer table'
echo PASS
