#!/usr/bin/env bash
# Installs every build and test dependency of MirrorCap from Debian 12 packages.
# Idempotent: installs only what is missing; safe to run again. Needs root (or sudo).
set -euo pipefail

packages=(
  build-essential cmake pkg-config ninja-build
  libopencv-dev libopencv-contrib-dev
  libeigen3-dev libceres-dev
  qt6-base-dev libqt6opengl6-dev libgl-dev qt6-charts-dev
  libcamera-dev libv4l-dev libjpeg-dev
  libavcodec-dev libavformat-dev libavutil-dev libswscale-dev ffmpeg
  libgtest-dev libgmock-dev libbenchmark-dev
  nlohmann-json3-dev libcli11-dev libspdlog-dev libfmt-dev
  xvfb xauth xdotool imagemagick   # looking at the GUI as a user: real key/mouse events, screenshots
  opencv-doc
  clang libfuzzer-14-dev   # scripts/fuzz.sh (libFuzzer targets) and scripts/sanitize.sh
  # The animated face (reconstruction/animation): meshes, glTF, headless EGL on Mesa's llvmpipe
  libtinyobjloader-dev libassimp-dev libtinygltf-dev
  libegl-dev libopengl-dev libegl-mesa0 libgl1-mesa-dri
  nodejs                   # runs the Khronos glTF validator in the tests (npm package, below)
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages already installed"
else
  echo "setup: installing ${#missing[@]} missing packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# The Khronos glTF validator (npm package gltf-validator), which tests/animation_test.cc runs
# through node on the face.glb it writes; installed into .tools/node (ignored by git).
root=$(cd "$(dirname "$0")/.." && pwd)
if [ ! -f "$root/.tools/node/node_modules/gltf-validator/package.json" ]; then
  if ! command -v npm >/dev/null 2>&1; then
    export DEBIAN_FRONTEND=noninteractive
    $SUDO apt-get install -y -q --no-install-recommends npm
  fi
  echo "setup: installing gltf-validator into $root/.tools/node"
  npm install --prefix "$root/.tools/node" --no-audit --no-fund gltf-validator@2.0.0-dev.3.10
else
  echo "setup: gltf-validator already installed"
fi
echo "setup: done"
