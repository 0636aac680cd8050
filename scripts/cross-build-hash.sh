#!/usr/bin/env bash
# T34, second build type (docs/logging.md "Cross-build reproducibility"): the
# same closed-loop run and the same replay with the `hrsg` of two build
# folders, and the SHA-256 of their decision logs (events.csv and
# timeseries.csv) compared. The builds must agree bit for bit: the project
# builds with -ffp-contract=off and without -ffast-math for this.
#
# Usage: scripts/cross-build-hash.sh BUILD_DIR_A BUILD_DIR_B
#   e.g. scripts/cross-build-hash.sh build build-asan   (Release vs ASan+UBSan)
#
# What runs, with each build's apps/hrsg:
#   1. hrsg run SCENARIO --policy POLICY --no-report   (truth plant, CVODE, IF97:
#      every tuner in shadow, the estimator, the input-quality fallbacks);
#   2. hrsg replay of build A's timeseries.csv from step 1 (the same input file
#      for both builds) with the same policy and seed.
# SCENARIO defaults to scenarios/sensor_faults_load_change.toml (4000 s: a load
# change with a NaN, a spike, a frozen sensor, a dropout, an out-of-range and
# a -Inf sample), POLICY to simplex:pinn (the PINN learns online, the Simplex
# look-ahead runs every step). Environment: HRSG_CROSS_SCENARIO,
# HRSG_CROSS_POLICY, HRSG_CROSS_KEEP=1 (keep the work folder).
#
# Exit status: 0 if all four files match; 1 on a mismatch, after printing, for
# each differing file, the first differing record (line number, seq, column,
# both lines) and the two builds' compiler flags; 2 on a usage error or if a
# command fails.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
if [ $# -ne 2 ]; then
  echo "usage: $0 BUILD_DIR_A BUILD_DIR_B" >&2
  exit 2
fi
scenario=${HRSG_CROSS_SCENARIO:-$root/scenarios/sensor_faults_load_change.toml}
policy=${HRSG_CROSS_POLICY:-simplex:pinn}
for d in "$1" "$2"; do
  if [ ! -x "$d/apps/hrsg" ]; then
    echo "cross-build-hash.sh: $d/apps/hrsg is not an executable (build the hrsg target there first)" >&2
    exit 2
  fi
done
[ -f "$scenario" ] || { echo "cross-build-hash.sh: no scenario file $scenario" >&2; exit 2; }
work=$(mktemp -d "${TMPDIR:-/tmp}/hrsg-cross.XXXXXX")
keep=${HRSG_CROSS_KEEP:-0}
trap '[ "$keep" = 1 ] || rm -rf "$work"' EXIT

# The seed of the run is the scenario's; the replay takes the same one.
seed=$(sed -n 's/^seed *= *\([0-9][0-9]*\).*/\1/p' "$scenario" | head -1)
seed=${seed:-0}

now_ms() { echo $(($(date +%s%N) / 1000000)); }
declare -A took_ms
step() {  # LABEL BUILD_DIR WHAT ARGS...: one hrsg command of one build, timed
  local label=$1 hrsg=$2/apps/hrsg what=$3 t0
  shift 3
  t0=$(now_ms)
  "$hrsg" "$what" "$@" --policy "$policy" --no-report --out "$work/$label/$what" >>"$work/$label.log" 2>&1 ||
    { echo "cross-build-hash.sh: $hrsg $what failed:" >&2; cat "$work/$label.log" >&2; exit 2; }
  took_ms[$label]=$((${took_ms[$label]:-0} + $(now_ms) - t0))
}

step A "$1" run "$scenario"
step B "$2" run "$scenario"
# Build A's recorded timeseries is the replay input of both builds.
cp "$work/A/run/timeseries.csv" "$work/replay-input.csv"
step A "$1" replay "$work/replay-input.csv" --seed "$seed"
step B "$2" replay "$work/replay-input.csv" --seed "$seed"
for l in A B; do
  d=$1
  [ "$l" = B ] && d=$2
  printf 'cross-build-hash: build %s = %s: run + replay in %d.%03d s\n' "$l" "$d" $((took_ms[$l] / 1000)) \
    $((took_ms[$l] % 1000))
done

# first_diff FILE_A FILE_B: the first differing line, its seq and column.
first_diff() {
  awk -v B="$2" '
    BEGIN { FS = "," }
    NR == 1 { for (i = 1; i <= NF; ++i) name[i] = $i }
    {
      if ((getline lb < B) <= 0) { printf "    first difference at line %d (seq %s): B ends here\n    A: %s\n", NR, $1, $0; found = 1; exit }
      if ($0 != lb) {
        printf "    first difference at line %d (seq %s)", NR, $1
        if (index($0, "\"") == 0 && index(lb, "\"") == 0) {
          n = split(lb, f, ",")
          if (n == NF) for (i = 1; i <= NF; ++i) if ($i != f[i]) { printf ", column %s: %s vs %s", name[i], $i, f[i]; break }
        }
        printf "\n    A: %s\n    B: %s\n", $0, lb
        found = 1; exit
      }
    }
    END {
      if (!found && (getline lb < B) > 0) printf "    first difference at line %d: A ends here\n    B: %s\n", NR + 1, lb
    }' "$1"
}

status=0
for f in run/events.csv run/timeseries.csv replay/events.csv replay/timeseries.csv; do
  a=$(sha256sum "$work/A/$f" | cut -d' ' -f1)
  b=$(sha256sum "$work/B/$f" | cut -d' ' -f1)
  records=$(($(wc -l <"$work/A/$f") - 1))
  if [ "$a" = "$b" ]; then
    echo "cross-build-hash: $f: MATCH sha256 $a ($records records)"
  else
    echo "cross-build-hash: $f: DIFFER sha256 $a (A) vs $b (B)"
    first_diff "$work/A/$f" "$work/B/$f"
    status=1
  fi
done
if [ "$status" != 0 ]; then
  for l in A B; do
    echo "  build $l: $(grep -E '"(build_type|cxx_flags)"' "$work/$l/run/manifest.json" | tr -s ' \n' ' ')"
  done
  echo "  (causes to look for: FMA contraction, -ffast-math, a different libm, uninitialised state; files kept in $work)"
  keep=1
  exit 1
fi
echo "cross-build-hash: $1 and $2 agree bit for bit on $(basename "$scenario") under $policy (run and replay)"
