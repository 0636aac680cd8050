#!/usr/bin/env bash
# Refactoring check (docs/architecture.md "Changing the code without changing
# its outputs"): the outputs of two builds of hrsg, compared file by file.
#
# Usage: scripts/output-hash.sh BUILD_DIR_A BUILD_DIR_B
#
# With each build's apps/hrsg, in its own work folder:
#   1. hrsg run of every shipped scenario (scenarios/*.toml, the 24 h one
#      included) under simplex:pinn (every tuner in shadow, the PINN learning,
#      the Simplex look-ahead every step) and under transient:pinn+lstm;
#   2. hrsg replay of build A's leak_step timeseries.csv (the same input for both);
#   3. hrsg compare of the paper's scenario under every policy, and a 3-seed
#      sweep of it over four policies.
# Every output file but manifest.json (it names the binary and the wall
# clock) is hashed with SHA-256; the two sets must be identical.
#
# Build A's hashes and replay input are cached in BUILD_DIR_A/output-hash-cache/
# under the SHA-256 of its binary and of the shipped scenarios and models, so
# comparing many candidates against one baseline runs the baseline once.
#
# Exit status: 0 if every file matches, 1 on a mismatch (the differing files
# are listed), 2 on a usage error or a failed command. HRSG_OUTPUT_KEEP=1 keeps
# the work folder and prints its path.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
[ $# -eq 2 ] || { echo "usage: $0 BUILD_DIR_A BUILD_DIR_B" >&2; exit 2; }
for d in "$1" "$2"; do
  [ -x "$d/apps/hrsg" ] || { echo "output-hash.sh: $d/apps/hrsg is not an executable" >&2; exit 2; }
done
work=$(mktemp -d "${TMPDIR:-/tmp}/hrsg-output-hash.XXXXXX")
if [ "${HRSG_OUTPUT_KEEP:-0}" = 1 ]; then echo "output-hash.sh: work folder $work" >&2; else trap 'rm -rf "$work"' EXIT; fi

outputs() {  # LABEL BUILD_DIR: every command of one build into $work/LABEL
  local label=$1 hrsg=$2/apps/hrsg out=$work/$1 s
  mkdir -p "$out"
  for s in "$root"/scenarios/*.toml; do
    for p in simplex:pinn transient:pinn+lstm; do
      "$hrsg" run "$s" --policy "$p" --no-report --out "$out/run/$(basename "$s" .toml)/$p" >>"$out.log" 2>&1 ||
        { echo "output-hash.sh: $hrsg run $s --policy $p failed (see $out.log)" >&2; exit 2; }
    done
  done
  [ -f "$work/replay-input.csv" ] || cp "$out/run/leak_step/simplex:pinn/timeseries.csv" "$work/replay-input.csv"
  "$hrsg" replay "$work/replay-input.csv" --policy simplex:pinn --seed 1 --no-report --out "$out/replay" >>"$out.log" 2>&1 ||
    { echo "output-hash.sh: $hrsg replay failed (see $out.log)" >&2; exit 2; }
  "$hrsg" compare "$root/scenarios/paper_load_ramp_leak.toml" --policies all --no-report --out "$out/compare" \
    >>"$out.log" 2>&1 || { echo "output-hash.sh: $hrsg compare failed (see $out.log)" >&2; exit 2; }
  "$hrsg" compare "$root/scenarios/paper_load_ramp_leak.toml" --policies fixed:pi,fixed:pi_tuned,fixed:lstm,transient:pinn \
    --seeds 1-3 --no-report --out "$out/sweep" >>"$out.log" 2>&1 ||
    { echo "output-hash.sh: $hrsg compare --seeds failed (see $out.log)" >&2; exit 2; }
  (cd "$out" && find . -type f ! -name manifest.json -print0 | sort -z | xargs -0 sha256sum) >"$work/$label.sha256"
}
# The key covers what the outputs depend on besides the binary: the shipped
# scenarios and models it reads from the source tree.
key=$( (sha256sum "$1/apps/hrsg"; cat "$root"/scenarios/*.toml "$root"/data/models/*) | sha256sum | cut -c1-16)
cache=$1/output-hash-cache/$key
if [ -f "$cache/A.sha256" ] && [ -f "$cache/replay-input.csv" ]; then
  cp "$cache/A.sha256" "$cache/replay-input.csv" "$work/"
else
  outputs A "$1"
  mkdir -p "$cache" && cp "$work/A.sha256" "$work/replay-input.csv" "$cache/" 2>/dev/null || true
fi
outputs B "$2"
n=$(wc -l <"$work/A.sha256")
if cmp -s "$work/A.sha256" "$work/B.sha256"; then
  echo "output-hash: $n of $n files identical ($1 vs $2)"
  exit 0
fi
echo "output-hash: files differ ($1 vs $2):"
diff "$work/A.sha256" "$work/B.sha256" | sed -n 's/^[<>] [0-9a-f]*  //p' | sort -u | sed 's/^/  /'
exit 1
