# Install layout and the Debian package (cmake/packaging.cmake):
# 1. `cmake --install --prefix /usr` into a DESTDIR: exactly the expected files, nothing outside
#    /usr (no conffile), the unit byte-identical to the source, and `systemd-analyze verify`
#    silent on the installed unit in that root (so ExecStart/ExecReload resolve there);
#    --prefix /opt/mct rewrites the unit's ExecStart to /opt/mct/bin/mctrackd.
# 2. `cpack -G DEB` (output in a temp dir; needs the built tree, as under ctest): control
#    fields (name, version from project(), maintainer, Depends from dpkg-shlibdeps naming
#    OpenCV, LCM, systemd, libc), root-owned contents, maintainer scripts, the packaged
#    mctrackd runs, and the packaged mctrack links no codec library but reads and writes PNGs
#    through its image I/O plugin (and says where it looked when the plugin is gone). ~30 s.
source "$(dirname "$0")/lib.bash"
B=${MCT_BUILD_DIR:?MCT_BUILD_DIR unset}
[ -f "$B/CPackConfig.cmake" ] || fail "no $B/CPackConfig.cmake: cmake/packaging.cmake not included"
for t in dpkg-deb dpkg-shlibdeps cpack systemd-analyze; do
  command -v $t >/dev/null || fail "$t not installed (tools/setup)"
done
VERSION=$(sed -n 's/^project(mctrack VERSION \([0-9.]*\).*/\1/p' "$SRC/CMakeLists.txt")
[ -n "$VERSION" ] || fail "no project(mctrack VERSION ...) in $SRC/CMakeLists.txt"

# --- 1. cmake --install ---
R="$WORK/root"
DESTDIR="$R" cmake --install "$B" --prefix /usr >"$WORK/install.log" 2>&1 ||
  fail "cmake --install: $(tail -n 5 "$WORK/install.log")"
want=(usr/bin/mctrack usr/bin/mctrackd usr/lib/mctrack/libmct_imageio_opencv.so
  usr/lib/systemd/system/mctrackd.service
  usr/share/mctrack/examples/mctrackd.yaml usr/share/doc/mctrack/README.md
  usr/share/doc/mctrack/daemon.md usr/share/doc/mctrack/lcm.md
  usr/share/mctrack/lcmtypes/object_pose_t.lcm usr/share/mctrack/python/mctrack/__init__.py
  usr/include/mctrack/lcmtypes/mctrack/object_pose_t.hpp)
for f in "${want[@]}"; do [ -f "$R/$f" ] || fail "not installed: /$f"; done
for f in usr/bin/mctrack usr/bin/mctrackd; do [ -x "$R/$f" ] || fail "/$f not executable"; done
top=$(cd "$R" && ls -A)
[ "$top" = usr ] || fail "installed outside /usr: $(echo $top)"
cmp -s "$R/usr/lib/systemd/system/mctrackd.service" "$SRC/daemon/systemd/mctrackd.service" ||
  fail "installed unit differs from daemon/systemd/mctrackd.service"
cmp -s "$R/usr/share/mctrack/examples/mctrackd.yaml" "$SRC/daemon/config/example.yaml" ||
  fail "installed example differs from daemon/config/example.yaml"
ndocs=$(ls "$SRC"/docs/*.md | wc -l)
[ "$(ls "$R"/usr/share/doc/mctrack/*.md | wc -l)" -eq $((ndocs + 1)) ] || fail "docs: not every docs/*.md + README.md"
n=$(cd "$R" && find . -type f | wc -l)
echo "ok: cmake --install: $n files, all under /usr, unit and example as in the source"

# verify resolves ExecStart=/usr/bin/mctrackd and ExecReload=/bin/kill inside the root, and
# the dependencies (network-online.target...) against the host's units copied there.
mkdir -p "$R/bin" "$R/etc/systemd/system"
cp /bin/kill "$R/bin/kill"
cp -rn /usr/lib/systemd/system/. "$R/usr/lib/systemd/system/"
verify() { systemd-analyze verify --man=no --generators=no --root="$R" \
  /usr/lib/systemd/system/mctrackd.service 2>&1 || true; }
out=$(verify)
[ -z "$out" ] || fail "systemd-analyze verify on the installed unit: $out"
mv "$R/usr/bin/mctrackd" "$WORK/mctrackd.moved"
out=$(verify)
in_text "$out" -q /usr/bin/mctrackd || fail "verify ignores a missing /usr/bin/mctrackd: $out"
mv "$WORK/mctrackd.moved" "$R/usr/bin/mctrackd"
echo "ok: systemd-analyze verify silent on the installed unit (and reports a missing binary)"

DESTDIR="$WORK/opt" cmake --install "$B" --prefix /opt/mct >/dev/null 2>&1 || fail "install --prefix /opt/mct"
grep -qx 'ExecStart=/opt/mct/bin/mctrackd --config /etc/mctrack/mctrackd.yaml' \
  "$WORK/opt/opt/mct/lib/systemd/system/mctrackd.service" || fail "unit ExecStart not rewritten for /opt/mct"
[ -x "$WORK/opt/opt/mct/bin/mctrackd" ] || fail "no /opt/mct/bin/mctrackd"
echo "ok: --prefix /opt/mct: ExecStart=/opt/mct/bin/mctrackd"

# --- 2. cpack -G DEB ---
# cpack first runs the build's `preinstall` target (= all): a no-op once ctest's build is done.
# -B: the package and cpack's staging tree go to a temp dir, not into the build dir.
P="$WORK/pkg"
t0=$(date +%s.%N)
cpack -G DEB --config "$B/CPackConfig.cmake" -B "$P" \
  >"$WORK/cpack.log" 2>&1 || fail "cpack -G DEB: $(tail -n 8 "$WORK/cpack.log")"
t1=$(date +%s.%N)
arch=$(dpkg --print-architecture)
DEB="$P/mctrack_${VERSION}_${arch}.deb"
[ -f "$DEB" ] || fail "no $DEB: $(ls "$P")"
field() { dpkg-deb -f "$DEB" "$1"; }
[ "$(field Package)" = mctrack ] || fail "Package: $(field Package)"
[ "$(field Version)" = "$VERSION" ] || fail "Version: $(field Version), want $VERSION"
[ "$(field Architecture)" = "$arch" ] || fail "Architecture: $(field Architecture)"
field Maintainer | grep -q '<.*@.*>' || fail "Maintainer: '$(field Maintainer)'"
desc=$(field Description)
[ "$(printf '%s\n' "$desc" | head -n 1)" = "multi-camera 6-DoF tracking of marker-covered rigid objects" ] &&
  [ "$(printf '%s\n' "$desc" | wc -l)" -ge 2 ] || fail "Description: $desc"
deps=$(field Depends)
for d in 'libopencv-core[0-9]' 'libopencv-contrib[0-9]' 'libopencv-imgcodecs[0-9]' \
  'libopencv-videoio[0-9]' 'liblcm[0-9]' 'libsystemd0' 'libc6 \(>= ' \
  'libstdc\+\+6' 'libyaml-cpp[0-9]' 'libspdlog'; do
  in_text "$deps" -qE "(^|, )$d" || fail "Depends lacks $d: $deps"
done
echo "ok: control: mctrack $VERSION $arch, $(printf '%s' "$deps" | tr ',' '\n' | wc -l) Depends from dpkg-shlibdeps"

list=$(dpkg-deb -c "$DEB")
for f in "${want[@]}"; do
  in_text "$list" -qE " \./$f\$" || fail "not in the package: /$f"
done
in_text "$list" -qE ' \./(etc|usr/local|opt|home|tmp)/' && fail "package has files outside /usr"
bad=$(printf '%s\n' "$list" | awk '$2 != "root/root"')
[ -z "$bad" ] || fail "files not owned by root/root: $bad"
in_text "$list" -qE '^-rwxr-xr-x .* \./usr/bin/mctrackd$' || fail "mctrackd mode: $list"
in_text "$list" -qE '^-rw-r--r-- .* \./usr/lib/systemd/system/mctrackd.service$' ||
  fail "unit mode"
dpkg-deb -x "$DEB" "$WORK/x"
cmp -s "$WORK/x/usr/lib/systemd/system/mctrackd.service" "$SRC/daemon/systemd/mctrackd.service" ||
  fail "packaged unit differs from the source (ExecStart: $(grep ExecStart= "$WORK/x/usr/lib/systemd/system/mctrackd.service"))"
"$WORK/x/usr/bin/mctrackd" --help >/dev/null 2>&1 || fail "packaged mctrackd --help fails"
"$WORK/x/usr/bin/mctrack" --help >/dev/null 2>&1 || fail "packaged mctrack --help fails"
# Image I/O is a plugin found at <bin>/../lib/mctrack: the packaged mctrack links no codec
# library, and writes (simulate) and reads (detect) PNGs through the packaged plugin.
ldd "$WORK/x/usr/bin/mctrack" | grep -qE 'imgcodecs|videoio|gdal|avcodec' &&
  fail "packaged mctrack links image/video codecs: $(ldd "$WORK/x/usr/bin/mctrack" | grep -E 'imgcodecs|videoio')"
env -u MCT_IMAGEIO_PLUGIN "$WORK/x/usr/bin/mctrack" simulate --preset box --frames 2 --threads 1 \
  --out "$WORK/sim" >"$WORK/sim.log" 2>&1 || fail "packaged mctrack simulate: $(tail -n 3 "$WORK/sim.log")"
env -u MCT_IMAGEIO_PLUGIN "$WORK/x/usr/bin/mctrack" detect "$WORK/sim/images" --out "$WORK/det.jsonl" \
  --dictionary DICT_4X4_50 --marker-size 0.045 --threads 1 >"$WORK/det.log" 2>&1 ||
  fail "packaged mctrack detect: $(tail -n 3 "$WORK/det.log")"
mv "$WORK/x/usr/lib/mctrack" "$WORK/plugin.moved"
env -u MCT_IMAGEIO_PLUGIN "$WORK/x/usr/bin/mctrack" detect "$WORK/sim/images" --out "$WORK/det2.jsonl" \
  --dictionary DICT_4X4_50 --marker-size 0.045 --threads 1 >"$WORK/det2.log" 2>&1 &&
  fail "packaged mctrack detect works without its plugin?"
grep -q "image I/O plugin not found: looked in $WORK/x/usr/lib/mctrack/" "$WORK/det2.log" ||
  fail "missing plugin: $(cat "$WORK/det2.log")"
mv "$WORK/plugin.moved" "$WORK/x/usr/lib/mctrack"
echo "ok: image I/O plugin: packaged mctrack links no codec library, simulate + detect PNGs through /usr/lib/mctrack"
echo "ok: contents: $(in_text "$list" -c '^-') files, root/root, unit as in the source, binaries run"

dpkg-deb -e "$DEB" "$WORK/ctl"
for s in postinst prerm postrm; do
  [ -x "$WORK/ctl/$s" ] || fail "no executable $s"
  sh -n "$WORK/ctl/$s" || fail "$s: syntax"
done
grep -q 'daemon-reload' "$WORK/ctl/postinst" || fail "postinst lacks daemon-reload"
grep -q 'enable' "$WORK/ctl/postinst" && fail "postinst must not enable the service (needs a site config)"
grep -q 'stop mctrackd.service' "$WORK/ctl/prerm" || fail "prerm does not stop the service"
printf 'ok: cpack -G DEB %.1f s, %s KiB, maintainer scripts postinst prerm postrm\n' \
  "$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')" "$(($(stat -c %s "$DEB") / 1024))"
echo PASS
