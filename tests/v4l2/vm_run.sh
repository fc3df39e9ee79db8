#!/usr/bin/env bash
# Runs one shell command inside a throw-away VM: a Debian kernel booted under
# qemu-system-x86_64 -accel tcg (no KVM needed) with the vivid V4L2 test driver loaded and the
# host's root shared read-only over 9p, so the command runs the host's own binaries.
#
#   vm_run.sh [--vivid OPTIONS] [--timeout S] WORK_DIR COMMAND
#   vm_run.sh --check      # prints the kernel/qemu it would use; exit 77 if something is missing
#
# The command's output (stdout + stderr) is printed on stdout, and its exit status is this
# script's. Exit 77: qemu, a kernel with vivid.ko, busybox-static, cpio or xz is missing (message
# on stderr). Exit 124: the VM reported no exit status in time (console: WORK_DIR/console.log.txt).
# docs/cameras.md, "Testing V4L2 on a real kernel", says how and how long.
#
# Inside the VM: an initramfs (built here, in WORK_DIR) of busybox-static and the modules of
# virtio_pci, 9pnet_virtio, 9p and vivid with their dependencies (from the kernel's own
# modules.dep), loaded in dependency order; then the host root mounted read-only over virtio-9p
# (the host's /tmp included: the command may read its files there) with the VM's own devtmpfs,
# proc and sysfs on it and a tmpfs on /run (TMPDIR, HOME: the only writable place), and the
# command run there in a chroot (as root, by /bin/sh). No network device (-nic none). The
# command's exit status comes back as a marker line on the serial console (stdio), then the VM
# powers off. The kernel is unpacked once and cached in WORK_DIR (see below).
# Environment: MCT_VM_KERNEL=VERSION picks a kernel in /boot (default: the newest with vivid.ko),
# MCT_VM_DEBUG=1 shows the kernel's boot messages on stderr.
set -euo pipefail

VIVID_OPTS="n_devs=1 node_types=0x1 input_types=0x0"
TIMEOUT=300
CHECK=0
while [ $# -gt 0 ]; do
  case $1 in
    --vivid) VIVID_OPTS=$2; shift 2 ;;
    --timeout) TIMEOUT=$2; shift 2 ;;
    --check) CHECK=1; shift ;;
    *) break ;;
  esac
done
unavailable() { echo "vm_run: $*" >&2; exit 77; }

QEMU=$(command -v qemu-system-x86_64) || unavailable "no qemu-system-x86_64 (package qemu-system-x86)"
[ -x /bin/busybox ] || unavailable "no /bin/busybox (package busybox-static)"
command -v cpio >/dev/null || unavailable "no cpio (package cpio)"
command -v xz >/dev/null || unavailable "no xz (package xz-utils)"
VIVID_KO=kernel/drivers/media/test-drivers/vivid/vivid.ko
pick_kernel() {
  local v
  if [ -n "${MCT_VM_KERNEL:-}" ]; then
    echo "$MCT_VM_KERNEL"
    return
  fi
  for f in $(ls -1 /boot/vmlinuz-* 2>/dev/null | sort -V -r); do
    v=${f#/boot/vmlinuz-}
    if [ -f "/lib/modules/$v/$VIVID_KO" ]; then
      echo "$v"
      return
    fi
  done
}
KVER=$(pick_kernel)
[ -n "$KVER" ] ||
  unavailable "no kernel in /boot with $VIVID_KO in /lib/modules/VERSION (package linux-image-amd64)"
KERNEL=/boot/vmlinuz-$KVER
MODDIR=/lib/modules/$KVER
[ -r "$KERNEL" ] || unavailable "cannot read $KERNEL"
[ -f "$MODDIR/modules.dep" ] || unavailable "no $MODDIR/modules.dep (run depmod $KVER)"
[ -f "$MODDIR/$VIVID_KO" ] || unavailable "kernel $KVER has no $VIVID_KO"
if [ "$CHECK" -eq 1 ]; then
  echo "vm_run: qemu $QEMU ($("$QEMU" --version | head -n 1)), kernel $KERNEL"
  exit 0
fi
[ $# -eq 2 ] || { echo "usage: vm_run.sh [--vivid OPTIONS] [--timeout S] WORK_DIR COMMAND" >&2; exit 2; }
WORK=$1
CMD=$2

# The modules, each after its dependencies (modules.dep lists a module's whole closure).
declare -A SEEN=()
ORDER=()
add_module() {  # $1 = path relative to MODDIR
  [ -n "${SEEN[$1]:-}" ] && return
  SEEN[$1]=1
  local deps dep
  deps=$(grep -m 1 "^$1:" "$MODDIR/modules.dep" | cut -d: -f2) ||
    { echo "vm_run: $1 not in $MODDIR/modules.dep" >&2; exit 1; }
  for dep in $deps; do add_module "$dep"; done
  ORDER+=("$1")
}
for m in kernel/drivers/virtio/virtio_pci.ko kernel/net/9p/9pnet_virtio.ko kernel/fs/9p/9p.ko \
         "$VIVID_KO"; do
  add_module "$m"
done

INITRD_DIR=$WORK/initramfs
rm -rf "$INITRD_DIR"
mkdir -p "$INITRD_DIR"/{bin,dev,proc,sys,mnt,modules}
cp /bin/busybox "$INITRD_DIR/bin/busybox"
: >"$INITRD_DIR/modules/order"
for m in "${ORDER[@]}"; do
  cp "$MODDIR/$m" "$INITRD_DIR/modules/"
  basename "$m" >>"$INITRD_DIR/modules/order"
done
printf '%s\n' "$VIVID_OPTS" >"$INITRD_DIR/modules/vivid.options"
printf '%s\n' "$CMD" >"$INITRD_DIR/cmd.sh"
# Markers with a per-run token, so that no output of the command can pass for one.
MARK=MCT-VM-$$-$RANDOM$RANDOM
printf '%s\n' "$MARK" >"$INITRD_DIR/mark"
cat >"$INITRD_DIR/init" <<'EOF'
#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin
MARK=$(cat /mark)
mount -t devtmpfs dev /dev
mount -t proc proc /proc
mount -t sysfs sys /sys
die() { echo "$MARK-ERROR: $*"; poweroff -f; }
for m in $(cat /modules/order); do
  opts=
  [ "$m" = vivid.ko ] && opts=$(cat /modules/vivid.options)
  insmod /modules/$m $opts || die "insmod $m $opts failed"
done
mount -t 9p -o ro,trans=virtio,version=9p2000.L,cache=loose,msize=262144 hostroot /mnt ||
  die "mounting the host root over 9p failed"
mount -t devtmpfs dev /mnt/dev && mount -t proc proc /mnt/proc && mount -t sysfs sys /mnt/sys &&
  mount -t tmpfs run /mnt/run || die "mounts in the chroot failed"
cp /cmd.sh /mnt/run/mct-vm-cmd.sh
echo "$MARK-BEGIN"
chroot /mnt /usr/bin/env -i PATH=/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin HOME=/run \
  TMPDIR=/run /bin/sh /run/mct-vm-cmd.sh </dev/null 2>&1
rc=$?
# A newline first: the output's last line may lack one (the host drops one empty line).
printf '\n%s-EXIT=%s\n' "$MARK" "$rc"
poweroff -f
EOF
chmod 0755 "$INITRD_DIR/init"
(cd "$INITRD_DIR" && find . | cpio -o -H newc --quiet) >"$WORK/initramfs.cpio"

# The kernel uncompressed, booted through its PVH entry (an ELF note; Debian's kernel has
# CONFIG_PVH): unpacking the xz bzImage under TCG took ~20 s of a 33 s run, the boot from the ELF
# ~12 s in all. Cached in WORK_DIR; the bzImage is the fallback if no xz stream is found.
BOOT=$WORK/vmlinux-$KVER
if [ ! -s "$BOOT" ] || [ "$BOOT" -ot "$KERNEL" ]; then
  off=$(LC_ALL=C grep -abo -m 1 $'\xfd7zXZ\x00' "$KERNEL" | head -n 1 | cut -d: -f1) || off=
  # From a file, not a pipe: xz stops after the stream, so tail's SIGPIPE would fail pipefail.
  if [ -n "$off" ] && tail -c +$((off + 1)) "$KERNEL" >"$BOOT.xz" &&
     xz -dc --single-stream "$BOOT.xz" >"$BOOT.tmp" 2>/dev/null &&
     [ "$(head -c 4 "$BOOT.tmp" | od -An -tx1 | tr -d ' ')" = 7f454c46 ]; then
    mv "$BOOT.tmp" "$BOOT"
  else
    echo "vm_run: could not unpack $KERNEL (booting it compressed: slower)" >&2
    rm -f "$BOOT.tmp"
    BOOT=$KERNEL
  fi
  rm -f "$WORK/vmlinux-$KVER.xz"
fi

# Boot. Kernel messages only with MCT_VM_DEBUG (quiet otherwise: the console carries the output).
# -cpu qemu64 (x86-64 baseline): starting mct_v4l2_check three times took 27-31 s under it,
# 37-41 s under -cpu max (whose AVX2 paths in glibc and OpenCV TCG emulates more slowly).
APPEND="console=ttyS0 panic=-1 rdinit=/init"
[ -n "${MCT_VM_DEBUG:-}" ] || APPEND="$APPEND quiet loglevel=1"
LOG=$WORK/console.log
rc=0
timeout --kill-after=5 "$TIMEOUT" "$QEMU" -accel tcg -cpu qemu64 -m 512 -smp 1 -no-reboot \
  -nodefaults -display none -nic none -serial stdio \
  -kernel "$BOOT" -initrd "$WORK/initramfs.cpio" -append "$APPEND" \
  -fsdev local,id=hostroot,path=/,security_model=none,readonly=on,multidevs=remap \
  -device virtio-9p-pci,fsdev=hostroot,mount_tag=hostroot \
  </dev/null >"$LOG" 2>"$WORK/qemu.stderr" || rc=$?
tr -d '\r' <"$LOG" >"$LOG.txt"
[ -z "${MCT_VM_DEBUG:-}" ] || sed "/^$MARK-BEGIN\$/,\$d" "$LOG.txt" >&2
status=$(sed -n "s/^$MARK-EXIT=\([0-9]*\)\$/\1/p" "$LOG.txt")
if ! grep -qx -- "$MARK-BEGIN" "$LOG.txt" || [ -z "$status" ]; then
  echo "vm_run: the VM gave no exit status (qemu exit $rc; console: $LOG.txt):" >&2
  tail -n 20 "$LOG.txt" >&2
  cat "$WORK/qemu.stderr" >&2
  exit 124
fi
sed -n "/^$MARK-BEGIN\$/,/^$MARK-EXIT=[0-9]*\$/p" "$LOG.txt" | sed '1d;$d' | sed '${/^$/d}'
exit "$status"
