#!/usr/bin/env bash
# Installs the Debian 12 packages aamfaceswap needs to build, test and run
# (clang and its libFuzzer runtime for the fuzz targets, docs/reliability.md).
# Runs apt-get through sudo when not root.
set -euo pipefail
PACKAGES=(
  meson ninja-build pkg-config g++
  libgstreamer1.0-dev libgstreamer-plugins-base1.0-dev
  gstreamer1.0-tools gstreamer1.0-plugins-base gstreamer1.0-plugins-good
  gstreamer1.0-plugins-ugly gstreamer1.0-libav
  libopencv-dev libeigen3-dev zlib1g-dev opencv-data libgtest-dev
  python3 python3-gi python3-gst-1.0
  curl ca-certificates
  clang libclang-rt-dev
  libdlib-dev libdlib-data
)
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends "${PACKAGES[@]}"
