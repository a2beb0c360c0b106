#!/usr/bin/env bash
# Quick start (1): install what is missing, build, and run the main job headless on the
# bundled replay fixture (fixtures/data), writing everything into ./out.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2 --target mirrorcap
data=fixtures/data
out=out
mkdir -p "$out"
mc=./build/mirrorcap

echo "== 1. calibrate the rig from the board take -> $out/rig.json"
$mc calibrate --input "$data/calib" --layout "$data/calib/layout.json" \
  --target chessboard:9x6:15 --out "$out/rig.json" --plot "$out/calibration_residuals.png"

echo "== 2. the face take and its views -> $out/views"
$mc info --input "$data/face" --layout "$data/face/layout.json"
$mc views --input "$data/face" --layout "$data/face/layout.json" --frame 0 --out "$out/views"

if $mc --help | grep -q '^  process'; then
  echo "== 3. track, reconstruct and ratio images -> $out/"
  $mc process --input "$data/face" --layout "$data/face/layout.json" --rig "$out/rig.json" --out "$out"
fi
echo "done: results in ./$out"
