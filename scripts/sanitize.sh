#!/usr/bin/env bash
# Builds the test suite with AddressSanitizer and UndefinedBehaviorSanitizer (GCC,
# -fsanitize=address,undefined, UB aborts) in build-asan/ and runs ctest there
# (docs/robustness.md).
#
#   scripts/sanitize.sh                 # every test program, the whole ctest
#   TARGETS="common_test rig_test" scripts/sanitize.sh 'AtomicFile|RigJson'
#                                       # only those programs, only tests matching the regex
#
# Environment: BUILD_DIR (default build-asan), TARGETS (ninja targets to build; default all),
# JOBS (default 2), LOCK (a file every build and the ctest run take with flock; default
# /tmp/mirrorcap-build.lock, LOCK= for none). Exit status: ctest's.
# The build takes about 3x the Release build's CPU time; build nothing else meanwhile, and
# edit no header: an object compiled against two versions of a header gives false reports.
set -euo pipefail
cd "$(dirname "$0")/.."
B=${BUILD_DIR:-build-asan}
JOBS=${JOBS:-2}
LOCK=${LOCK-/tmp/mirrorcap-build.lock}
REGEX=${1:-}
locked() { if [ -n "$LOCK" ]; then flock "$LOCK" "$@"; else "$@"; fi; }

# Eigen turns its own aligned allocator on under ASan (__SANITIZE_ADDRESS__), but libceres is
# built without ASan and uses plain malloc: an Eigen matrix Ceres allocates and our code frees
# (ceres::GradientChecker's ProbeResults) reads the allocator's header before the block, a
# false heap-buffer-overflow. glibc's and ASan's malloc are both 16-byte aligned, which is all
# Eigen needs without AVX, so every object uses malloc as libceres does.
FLAGS="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
FLAGS="$FLAGS -DEIGEN_MALLOC_ALREADY_ALIGNED=1"
# Configured every time, so a changed FLAGS reaches an existing build-asan/ (a full rebuild).
locked cmake -S . -B "$B" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS="$FLAGS" -DCMAKE_C_FLAGS="$FLAGS" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DMIRRORCAP_BUILD_BENCH=OFF >/dev/null
# shellcheck disable=SC2086
locked cmake --build "$B" -j"$JOBS" ${TARGETS:+--target $TARGETS}
# The CLI tests run build-asan/mirrorcap, so it is sanitized too. The live tests LD_PRELOAD
# their fake camera library, which ASan would otherwise refuse to start behind.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:verify_asan_link_order=0:abort_on_error=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
# Mesa's llvmpipe (the animation renderer's EGL context: libLLVM-15 and a swrast driver it
# dlcloses, so the stacks name no module) and fontconfig (under Qt) leak a few hundred bytes at
# exit; that cannot be suppressed by name, so the tests loading them run without the leak
# check. Their address and UB errors still stop them.
# With a regex, one run of what it picks (set ASAN_OPTIONS=detect_leaks=0 yourself for those).
GL_TESTS='^(Animation|Gui|Ui)'
if [ -n "$REGEX" ]; then
  locked ctest --test-dir "$B" --output-on-failure -R "$REGEX"
  exit
fi
status=0
locked ctest --test-dir "$B" --output-on-failure -E "$GL_TESTS" || status=$?
ASAN_OPTIONS="${ASAN_OPTIONS/detect_leaks=1/detect_leaks=0}" \
  locked ctest --test-dir "$B" --output-on-failure -R "$GL_TESTS" || status=$?
exit "$status"
