#!/usr/bin/env bash
# Installs what is missing, builds everything (Release) and runs the whole
# test suite with CTest; then (docs/logging.md, reliability tests T10, T11, T38):
#  1. the whole suite again under AddressSanitizer (+ LeakSanitizer) and
#     UndefinedBehaviorSanitizer in build-asan (HRSG_SANITIZE=ON), every
#     report fatal; tests labelled `slow`, `external` or `heavy` are left
#     out there (they run in the Release pass): `external` marks tests whose
#     subject is another process (the headless-browser rendering of the
#     report, kill -9 durability), `heavy` tests of 20 s or more under the
#     sanitizers that check numbers, bytes or figures of whole runs (about
#     500 of the sanitized pass's 1500 CPU seconds, for code shorter tests
#     drive under the sanitizers too; docs/testing.md);
#     then scripts/cross-build-hash.sh build build-asan (T34: the two build
#     types write the same decision logs, bit for bit);
#  2. a short libFuzzer run of every fuzz target (scripts/fuzz.sh, clang,
#     build-fuzz), 20 s each.
# HRSG_SANITIZE_TESTS=0 or HRSG_FUZZ_SECONDS=0 skips a step (local use only;
# CI runs both).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
jobs=${HRSG_JOBS:-$(nproc)}
# Each stage's wall time, printed at the end (CI's budget is 45 minutes).
t0=$(date +%s)
times=()
stage() { local now; now=$(date +%s); times+=("$1 $((now - t0)) s"); t0=$now; }
trap 'echo "test.sh: ${times[*]/%/,}"' EXIT
"$root/scripts/install-deps.sh"
stage install
"$root/scripts/build.sh"
stage release-build
ctest --test-dir "${HRSG_BUILD_DIR:-$root/build}" --output-on-failure -j "$jobs"
stage release-tests

if [ "${HRSG_SANITIZE_TESTS:-1}" != 0 ]; then
  asan=${HRSG_ASAN_BUILD_DIR:-$root/build-asan}
  # The executables of the `slow` and `external` tests, which this pass does
  # not run, are not built (HRSG_SKIP_TEST_LABELS). -O1 -g1 (line tables) without NDEBUG: asserts (Eigen's bounds checks
  # included) stay on, and the build takes about half the time of -O2 -g
  # (measured on report.cc: 23 s against 44 s), which keeps CI inside its
  # 45-minute budget; -O1 is what the sanitizers' documentation recommends.
  gen=()
  [ -f "$asan/CMakeCache.txt" ] || gen=(-G Ninja)
  cmake -S "$root" -B "$asan" "${gen[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1" \
    -DHRSG_SANITIZE=ON -DHRSG_BUILD_BENCH=OFF "-DHRSG_SKIP_TEST_LABELS=slow;external" >/dev/null
  cmake --build "$asan" -j "$jobs"
  stage sanitizer-build
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  export LSAN_OPTIONS=suppressions=$root/tests/fuzz/lsan.supp:print_suppressions=0
  # Lean: not the slow, external and heavy labels (`heavy`: a test of 20 s
  # or more under the sanitizers that asserts numbers, bytes or figures of
  # whole runs, its code driven here by shorter tests; docs/testing.md).
  ctest --test-dir "$asan" --output-on-failure -j "$jobs" -LE "slow|external|heavy"
  # T34 on a second build type: the Release and the sanitizer build's hrsg
  # must write the same decision logs, bit for bit (a run and a replay).
  bash "$root/scripts/cross-build-hash.sh" "${HRSG_BUILD_DIR:-$root/build}" "$asan"
  stage sanitizer-tests+hash
fi

if [ "${HRSG_FUZZ_SECONDS:-20}" != 0 ]; then
  bash "$root/scripts/fuzz.sh" "${HRSG_FUZZ_SECONDS:-20}"
  stage fuzz
fi
