#!/usr/bin/env bash
# Fuzzes the input parsers (reliability tests T10, T11) with libFuzzer under
# AddressSanitizer + UndefinedBehaviorSanitizer:
#   fuzz_scenario    scenarios/scenario.h ParseScenario
#   fuzz_csv         plant/csv_table.h CsvTable::Parse (+ Numeric on every column)
#   fuzz_model_file  plant/model_file.h LoadReducedModelParams
# Usage: scripts/fuzz.sh [SECONDS_PER_TARGET (default 60)] [TARGET...]
#   CI (scripts/test.sh): 20 s per target.  Long run: scripts/fuzz.sh 3600
# Builds with clang in build-fuzz ($HRSG_FUZZ_BUILD_DIR); seeds are
# tests/fuzz/corpus/<target>/ (read only), new inputs go to
# build-fuzz/corpus/<target>/, crash/leak/timeout reproducers to
# build-fuzz/artifacts/<target>/ (copy one into tests/fuzz/corpus/<target>/ to
# make it a regression test: the normal build replays that folder in CTest).
# Writes build-fuzz/fuzz-summary.md (executions, coverage, features, crashes
# per target) and exits non-zero if any target found a crash, a leak, a
# sanitizer report or an input taking > 1 s.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
secs=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(scenario csv model_file)
build=${HRSG_FUZZ_BUILD_DIR:-$root/build-fuzz}
jobs=${HRSG_JOBS:-$(nproc)}
cxx=${HRSG_FUZZ_CXX:-clang++}
command -v "$cxx" >/dev/null || { echo "fuzz.sh: $cxx not found (scripts/install-deps.sh installs clang)" >&2; exit 1; }

# The libraries are built without -Werror here (clang warns where GCC does
# not, in code the fuzz targets only link); the fuzz targets themselves are
# always -Werror (tests/fuzz/CMakeLists.txt).
# -O1 (asserts on), as libFuzzer's documentation builds its targets; it
# also halves the build time against -O2 (scripts/test.sh, CI's budget).
gen=()
[ -f "$build/CMakeCache.txt" ] || gen=(-G Ninja)
env -u CI cmake -S "$root" -B "$build" "${gen[@]}" -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHRSG_FUZZ=ON \
  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1" -DHRSG_BUILD_BENCH=OFF >/dev/null
env -u CI cmake --build "$build" -j "$jobs" --target "${targets[@]/#/fuzz_}"

summary=$build/fuzz-summary.md
{
  echo "# Fuzz run $(date -u +%Y-%m-%dT%H:%M:%SZ): ${secs} s per target, $("$cxx" --version | head -1)"
  echo
  echo "| target | seconds | executions | exec/s | coverage (edges) | features | corpus | crashes |"
  echo "|---|---:|---:|---:|---:|---:|---:|---:|"
} >"$summary"
failed=0
for t in "${targets[@]}"; do
  corpus=$build/corpus/$t
  artifacts=$build/artifacts/$t
  rm -rf "$artifacts"
  mkdir -p "$corpus" "$artifacts"
  log=$build/fuzz-$t.log
  set +e
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$build/tests/fuzz/fuzz_$t" -max_total_time="$secs" -timeout=1 -rss_limit_mb=2048 -max_len=65536 \
    -print_final_stats=1 -artifact_prefix="$artifacts/" "$corpus" "$root/tests/fuzz/corpus/$t" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  ft=$(grep -o 'ft: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  corp=$(grep -o 'corp: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  crashes=$(find "$artifacts" -type f | wc -l)
  echo "| $t | $secs | ${execs:-?} | ${rate:-?} | ${cov:-?} | ${ft:-?} | ${corp:-?} | $crashes |" >>"$summary"
  if [ $rc -ne 0 ] || [ "$crashes" -ne 0 ]; then
    echo "fuzz.sh: fuzz_$t failed (exit $rc, $crashes reproducer(s) in $artifacts); log: $log" >&2
    tail -40 "$log" >&2
    failed=1
  fi
done
cat "$summary"
exit $failed
