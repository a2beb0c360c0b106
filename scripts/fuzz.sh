#!/usr/bin/env bash
# Builds MirrorCap's libFuzzer targets (fuzz/) with AddressSanitizer and UndefinedBehavior-
# Sanitizer in build-fuzz/ (clang; only the libraries the targets need) and runs each target
# for a bounded time over a seed corpus made from the committed fixtures (fixtures/data) and
# fuzz/seeds. Not part of ctest.
#
#   scripts/fuzz.sh [seconds per target, default 60] [target ...]
#
# Findings land in build-fuzz/artifacts/<target>/ (crash-*, leak-*, timeout-*; replaced by the
# next run of that target: turn each into a regression test first); the last
# lines print time and executions per target. Environment: JOBS (default 2), and LOCK, a file
# every build and run takes with flock (default /tmp/mirrorcap-build.lock; LOCK= for none).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
SECONDS_PER_TARGET=${1:-60}
shift || true
ALL=(fuzz_layout fuzz_rig fuzz_session fuzz_tracks fuzz_history fuzz_target_spec fuzz_take fuzz_image_folder)
[ "$#" -gt 0 ] && TARGETS=("$@") || TARGETS=("${ALL[@]}")
JOBS=${JOBS:-2}
LOCK=${LOCK-/tmp/mirrorcap-build.lock}
B=$ROOT/build-fuzz
locked() { if [ -n "$LOCK" ]; then flock "$LOCK" "$@"; else "$@"; fi; }

command -v clang++ >/dev/null || { echo "fuzz: clang++ missing (scripts/setup.sh)"; exit 2; }
ls /usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1 ||
  { echo "fuzz: libFuzzer missing (libfuzzer-14-dev; scripts/setup.sh)"; exit 2; }

# Only the parsers' libraries: no tests, benchmarks, live capture or GUI.
locked cmake -S "$ROOT" -B "$B" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DMIRRORCAP_BUILD_FUZZ=ON \
  -DMIRRORCAP_BUILD_TESTS=OFF -DMIRRORCAP_BUILD_BENCH=OFF -DMIRRORCAP_BUILD_LIVE=OFF \
  -DMIRRORCAP_BUILD_GUI=OFF --no-warn-unused-cli >/dev/null
locked cmake --build "$B" -j"$JOBS" --target "${TARGETS[@]}"

# Seed corpus: the fixtures' JSON and frames, and fuzz/seeds.
S=$B/seeds
rm -rf "$S"
mkdir -p "$S"
D=$ROOT/fixtures/data
SEP=$'\n====\n'
seed() { mkdir -p "$S/$1"; cp "$2" "$S/$1/$(basename "$(dirname "$2")")_$(basename "$2")"; }
for f in "$D"/*/layout.json; do seed fuzz_layout "$f"; done
for f in "$D"/*/rig_truth.json; do seed fuzz_rig "$f"; seed fuzz_take "$f"; done
seed fuzz_take "$ROOT/fuzz/seeds/take.json"
seed fuzz_tracks "$ROOT/fuzz/seeds/tracks2d.csv"
seed fuzz_history "$ROOT/fuzz/seeds/history_edit.json"
mkdir -p "$S/fuzz_target_spec"
i=0
while read -r spec; do printf '%s' "$spec" >"$S/fuzz_target_spec/spec_$i"; i=$((i + 1)); done <"$ROOT/fuzz/seeds/target_specs.txt"
mkdir -p "$S/fuzz_session"
for d in calib face; do
  { cat "$ROOT/fuzz/seeds/session.json"; printf '%s' "$SEP"; cat "$D/$d/layout.json"; printf '%s' "$SEP"
    cat "$ROOT/fuzz/seeds/tracks2d.csv"; printf '%s' "$SEP"; cat "$ROOT/fuzz/seeds/tracks2d.csv"
    printf '%s' "$SEP"; cat "$ROOT/fuzz/seeds/history.json"; printf '%s' "$SEP"; cat "$D/$d/rig_truth.json"
  } >"$S/fuzz_session/$d"
done
mkdir -p "$S/fuzz_image_folder"
# Names, then the first file's bytes: a real 640x360 frame (cut to its header and first rows,
# libFuzzer's -max_len keeps inputs small) and a mask the scanner must ignore.
{ printf 'frame_0000.png\nframe_0001.png\nframe_0002.png\nmask.png'; printf '%s' "$SEP"; head -c 3000 "$D/calib/frame_0000.png"; } >"$S/fuzz_image_folder/png"
{ printf 'img000001.jpg\nimg000002.jpg\nimg000004.jpg'; printf '%s' "$SEP"; printf '\xff\xd8\xff\xc0\x00\x11\x08\xea\x60\xea\x60\x03'; } >"$S/fuzz_image_folder/jpeg_gap"
{ printf 'take_12.tif\ntake_13.tif\nother_1.png'; printf '%s' "$SEP"; printf 'II*\x00\x08\x00\x00\x00\x02\x00\x00\x01\x04\x00\x01\x00\x00\x00\x60\xea\x00\x00\x01\x01\x04\x00\x01\x00\x00\x00\x60\xea\x00\x00'; } >"$S/fuzz_image_folder/tiff_mixed"

mkdir -p "$B/corpus" "$B/artifacts"
SUMMARY=()
status=0
for t in "${TARGETS[@]}"; do
  rm -rf "$B/artifacts/$t"  # this run's findings only (the corpus keeps growing)
  mkdir -p "$B/corpus/$t" "$B/artifacts/$t"
  log=$B/artifacts/$t/run.log
  echo "fuzz: $t for ${SECONDS_PER_TARGET}s"
  set +e
  locked "$B/fuzz/$t" -max_total_time="$SECONDS_PER_TARGET" -timeout=10 -rss_limit_mb=2560 \
    -max_len=65536 -print_final_stats=1 -artifact_prefix="$B/artifacts/$t/" \
    "$B/corpus/$t" "$S/$t" >"$log" 2>&1
  rc=$?
  set -e
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo '?')
  secs=$(grep -o 'Done [0-9]* runs in [0-9]* second' "$log" | grep -o 'in [0-9]*' | grep -o '[0-9]*' || echo "$SECONDS_PER_TARGET")
  found=$(ls "$B/artifacts/$t" | grep -v run.log | tr '\n' ' ' || true)
  [ "$rc" -ne 0 ] && status=1
  SUMMARY+=("$(printf '%-18s %6ss %12s execs  rc=%d  %s' "$t" "$secs" "$runs" "$rc" "${found:-no findings}")")
done
printf '%s\n' "fuzz: summary (target, time, executions, exit status, findings)" "${SUMMARY[@]}"
exit $status
