#!/usr/bin/env bash
# Builds a minimal Linux VM for the hardware-in-the-loop tests: the Debian
# kernel of the target architecture, its CAN modules (can, can-raw, can-dev,
# vcan), busybox, can-utils and glibc, all from Debian packages fetched with
# `apt-get download` and unpacked with `dpkg -x` (nothing is installed on the
# host). A payload folder (test binaries, recordings, a `run.sh`) goes into
# the initramfs at /payload; the init script sets up vcan0 and runs it.
#
#   tests/hil/build-vm.sh ARCH OUT_DIR PAYLOAD_DIR      ARCH: x86_64 | aarch64
# Writes OUT_DIR/vmlinuz and OUT_DIR/initrd.cpio.gz.
set -euo pipefail
arch=$1 out=$(realpath -m "$2") payload=$(realpath "$3")
here=$(cd "$(dirname "$0")" && pwd)

case "$arch" in
  x86_64) deb_arch=amd64 triplet=x86_64-linux-gnu ;;
  aarch64) deb_arch=arm64 triplet=aarch64-linux-gnu ;;
  *) echo "build-vm: unknown arch $arch" >&2; exit 2 ;;
esac

# Debian packages are cached beside the VM folders, shared by every payload.
cache=${I2X_HIL_CACHE:-$(dirname "$out")/debs-$arch}
mkdir -p "$cache"
meta_pkg="linux-image-$deb_arch"
[ "$deb_arch" = amd64 ] || meta_pkg="$meta_pkg:$deb_arch"

resolve_kernel() {
  apt-cache depends "$meta_pkg" 2>/dev/null | sed -n 's/^ *Depends: \(linux-image-[0-9][^ ]*\)$/\1/p' | head -1
}
# apt-cache takes seconds on a busy host: the answer is kept with the cache
# (delete the cache folder to pick up a newer kernel).
kernel_pkg=$(cat "$cache/kernel-package" 2>/dev/null || true)
if [ -z "$kernel_pkg" ]; then
  kernel_pkg=$(resolve_kernel)
  if [ -z "$kernel_pkg" ]; then
    apt-get update -q </dev/null >/dev/null
    kernel_pkg=$(resolve_kernel)
  fi
  [ -n "$kernel_pkg" ] || { echo "build-vm: cannot resolve $meta_pkg" >&2; exit 1; }
  kernel_pkg=${kernel_pkg%%:*}
  echo "$kernel_pkg" > "$cache/kernel-package"
fi

pkgs=("$kernel_pkg" busybox-static can-utils libc6)
missing_debs() {
  for p in "${pkgs[@]}"; do ls "$cache/${p}_"*"_$deb_arch.deb" >/dev/null 2>&1 || echo "$p"; done
}
fetch() {
  # apt warns that root downloads unsandboxed; that is expected here.
  (cd "$cache" && apt-get download -q "${@/%/:$deb_arch}" </dev/null 2>&1 | grep -v unsandboxed >&2) || true
}
need=($(missing_debs))
if [ ${#need[@]} -gt 0 ]; then fetch "${need[@]}"; fi
need=($(missing_debs))
if [ ${#need[@]} -gt 0 ]; then apt-get update -q </dev/null >/dev/null; fetch "${need[@]}"; fi
need=($(missing_debs))
[ ${#need[@]} -eq 0 ] || { echo "build-vm: could not download ${need[*]}" >&2; exit 1; }

# The base image (kernel, modules, busybox, can-utils, libraries) depends only
# on the kernel package: built once per cache and shared by every payload. The
# payload and init go in a second archive; the kernel unpacks both in turn.
base="$cache/base-$kernel_pkg"
if [ ! -f "$base/initrd.cpio.gz" ] || [ ! -f "$base/vmlinuz" ]; then
  tmp="$base.tmp.$$"
  rm -rf "$tmp" && mkdir -p "$tmp"
  stage="$tmp/stage"
  mkdir -p "$stage"
  for p in "${pkgs[@]}"; do dpkg -x "$cache/${p}_"*"_$deb_arch.deb" "$stage"; done

  root="$tmp/root"
  mkdir -p "$root"/{bin,sbin,dev,proc,sys,tmp,etc,lib/modules,usr/bin}
  cp "$stage/bin/busybox" "$root/bin/busybox"
  for tool in candump canplayer cansend cangen; do cp "$stage/usr/bin/$tool" "$root/usr/bin/"; done
  # glibc for can-utils and the project's dynamically linked binaries.
  mkdir -p "$root/lib/$triplet" "$root/lib64"
  cp -a "$stage/lib/$triplet/." "$root/lib/$triplet/" 2>/dev/null || true
  cp -a "$stage/usr/lib/$triplet/." "$root/lib/$triplet/" 2>/dev/null || true
  if [ "$arch" = x86_64 ]; then
    ln -sf "../lib/$triplet/ld-linux-x86-64.so.2" "$root/lib64/ld-linux-x86-64.so.2"
  else
    ln -sf "$triplet/ld-linux-aarch64.so.1" "$root/lib/ld-linux-aarch64.so.1"
  fi
  # libstdc++ and libgcc for C++ binaries: from the cross sysroot or the host.
  if [ "$arch" = x86_64 ]; then
    for lib in libstdc++.so.6 libgcc_s.so.1; do cp -L "/usr/lib/$triplet/$lib" "$root/lib/$triplet/"; done
  else
    for lib in libstdc++.so.6 libgcc_s.so.1; do cp -L "/usr/$triplet/lib/$lib" "$root/lib/$triplet/"; done
  fi

  moddir=$(ls -d "$stage"/lib/modules/* | head -1)
  for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
    src="$moddir/kernel/$m"
    if [ -f "$src" ]; then cp "$src" "$root/lib/modules/"
    elif [ -f "$src.xz" ]; then xz -dc "$src.xz" > "$root/lib/modules/$(basename "$m")"
    else echo "build-vm: module $m missing in $kernel_pkg" >&2; exit 1; fi
  done

  cp "$(ls "$stage"/boot/vmlinuz-* | head -1)" "$tmp/vmlinuz"
  (cd "$root" && find . | cpio -o -H newc --quiet | gzip -1) > "$tmp/initrd.cpio.gz"
  rm -rf "$stage" "$root"
  rm -rf "$base" && mv "$tmp" "$base"
fi

rm -rf "$out/root" "$out/stage"
root="$out/root"
mkdir -p "$root/payload"
cp "$here/init.sh" "$root/init"
chmod +x "$root/init"
cp -a "$payload/." "$root/payload/"
cp "$base/vmlinuz" "$out/vmlinuz"
{ cat "$base/initrd.cpio.gz"; (cd "$root" && find . | cpio -o -H newc --quiet | gzip -1); } > "$out/initrd.cpio.gz"
rm -rf "$root"
echo "build-vm: $arch $kernel_pkg -> $out ($(du -h "$out/initrd.cpio.gz" | cut -f1) initrd)"
