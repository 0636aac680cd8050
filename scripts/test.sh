#!/usr/bin/env bash
# Installs what is missing, builds everything (Release) and runs the whole
# test suite with CTest; then (docs/logging.md, reliability tests T10, T11, T38):
#  1. the whole suite again under AddressSanitizer (+ LeakSanitizer) and
#     UndefinedBehaviorSanitizer in build-asan (HRSG_SANITIZE=ON), every
#     report fatal; tests labelled `slow` or `external` are left out there
#     (they run in the Release pass): `external` marks tests whose subject is
#     another process (the headless-browser rendering of the report, kill -9
#     durability), 360 of the sanitized pass's ~1500 CPU seconds for code the
#     other integration tests already drive under the sanitizers;
#     then scripts/cross-build-hash.sh build build-asan (T34: the two build
#     types write the same decision logs, bit for bit);
#  2. a short libFuzzer run of every fuzz target (scripts/fuzz.sh, clang,
#     build-fuzz), 30 s each.
# HRSG_SANITIZE_TESTS=0 or HRSG_FUZZ_SECONDS=0 skips a step (local use only;
# CI runs both).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
jobs=${HRSG_JOBS:-$(nproc)}
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
ctest --test-dir "${HRSG_BUILD_DIR:-$root/build}" --output-on-failure -j "$jobs"

if [ "${HRSG_SANITIZE_TESTS:-1}" != 0 ]; then
  asan=${HRSG_ASAN_BUILD_DIR:-$root/build-asan}
  start=$(date +%s)
  # -O1 -g1 (line tables) without NDEBUG: asserts (Eigen's bounds checks
  # included) stay on, and the build takes about half the time of -O2 -g
  # (measured on report.cc: 23 s against 44 s), which keeps CI under its
  # 30 minutes; -O1 is what the sanitizers' documentation recommends anyway.
  cmake -S "$root" -B "$asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1" \
    -DHRSG_SANITIZE=ON -DHRSG_BUILD_BENCH=OFF >/dev/null
  cmake --build "$asan" -j "$jobs"
  built=$(date +%s)
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  export LSAN_OPTIONS=suppressions=$root/tests/fuzz/lsan.supp:print_suppressions=0
  # Lean: not the slow and external labels, nor PiTuning's two-start
  # convergence test (a unit test of tune-pi's optimiser, 24 s in Release
  # and minutes under the sanitizers; its code paths run in the other
  # PiTuning tests here too).
  ctest --test-dir "$asan" --output-on-failure -j "$jobs" -LE "slow|external" -E "^PiTuning\.TwoStartsReachOneOptimum"
  # T34 on a second build type: the Release and the sanitizer build's hrsg
  # must write the same decision logs, bit for bit (a run and a replay).
  bash "$root/scripts/cross-build-hash.sh" "${HRSG_BUILD_DIR:-$root/build}" "$asan"
  echo "test.sh: sanitizer build $((built - start)) s, sanitizer tests and cross-build hash $(( $(date +%s) - built )) s"
fi

if [ "${HRSG_FUZZ_SECONDS:-30}" != 0 ]; then
  bash "$root/scripts/fuzz.sh" "${HRSG_FUZZ_SECONDS:-30}"
fi
