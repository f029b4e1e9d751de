#!/usr/bin/env bash
# Installs every Debian package calibd's build, tests and benchmarks need.
# Idempotent: packages already present are left alone; apt-get runs only when one is missing.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libopencv-dev libopencv-contrib-dev libceres-dev libeigen3-dev libspdlog-dev libfmt-dev libyaml-cpp-dev
  nlohmann-json3-dev libcli11-dev libgtest-dev libgmock-dev libbenchmark-dev
  libsystemd-dev libturbojpeg0-dev libjpeg-dev libcamera-dev libcivetweb-dev
  clang-14 libclang-rt-14-dev systemd python3 python3-yaml
  chromium fonts-dejavu-core
)
if [ "${CALIBD_KERNEL_TESTS:-1}" != 0 ]; then
  # Kernel tests: boot Debian's kernel under qemu with vivid/vimc (tests/kernel).
  PACKAGES+=(qemu-system-x86 busybox-static v4l-utils libcamera-tools libcamera-ipa cpio kmod xz-utils)
fi

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" = 0 ] || SUDO=sudo
  echo "setup: installing ${missing[*]}" >&2
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
