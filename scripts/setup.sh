#!/usr/bin/env bash
# Installs every build and test dependency of MirrorCap from Debian 12 packages.
# Idempotent: installs only what is missing; safe to run again. Needs root (or sudo).
set -euo pipefail

packages=(
  build-essential cmake pkg-config ninja-build
  libopencv-dev libopencv-contrib-dev
  libeigen3-dev libceres-dev
  qt6-base-dev libqt6opengl6-dev libgl-dev
  libcamera-dev libv4l-dev libjpeg-dev
  libavcodec-dev libavformat-dev libavutil-dev libswscale-dev ffmpeg
  libgtest-dev libgmock-dev libbenchmark-dev
  nlohmann-json3-dev libcli11-dev libspdlog-dev libfmt-dev
  xvfb xauth
  opencv-doc
  clang libfuzzer-14-dev   # scripts/fuzz.sh (libFuzzer targets) and scripts/sanitize.sh
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages already installed"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "setup: installing ${#missing[@]} missing packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
echo "setup: done"
