#!/usr/bin/env bash
# Quick start (1): install what is missing, build, and run the main job headless on the
# bundled replay fixture, writing everything into ./out.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2 --target mirrorcap mirrorcap-simulate
fixture=fixtures/data/default
mkdir -p out
echo "== replay source and layout"
./build/mirrorcap info --input "$fixture/face" --layout "$fixture/face/layout.json"
echo "== views of the neutral frame -> out/views"
./build/mirrorcap views --input "$fixture/face" --layout "$fixture/face/layout.json" --frame 0 --out out/views
echo "done: results in ./out"
