#!/usr/bin/env bash
# Throughput of a study over MPI (issue 24 item 1, docs/studies.md "Over MPI
# and Slurm"): simulated days per wall-clock second of one campaign at
# N = 1 and N = 2 ranks, one cell at a time per rank (--threads 1), and the
# parallel efficiency days_per_s(2) / (2 days_per_s(1)). A Google Benchmark
# does not fit a job that mpirun starts; each figure is the median of REPS
# (default 3) timings of the whole `mpirun -n N hrsg campaign ...` (MPI
# start-up and the summaries included).
#
# Usage: bench/mpi_throughput.sh BUILD_DIR [SCRIPTS] [SCRIPT_S] [REPS]
#   SCRIPTS   fault scripts (default 16), SCRIPT_S their length (default 3600 s):
#             16 x 3600 s = 0.667 simulated days on the truth plant, every
#             registered policy in turn (every tuner in shadow, as a campaign runs)
# Prints one line per timing and a summary; exit 2 on a usage error or a failed run.
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: $0 BUILD_DIR [SCRIPTS] [SCRIPT_S] [REPS]" >&2; exit 2; }
hrsg=$1/apps/hrsg
scripts=${2:-16}
script_s=${3:-3600}
reps=${4:-3}
[ -x "$hrsg" ] || { echo "mpi_throughput.sh: $hrsg is not an executable" >&2; exit 2; }
command -v mpirun >/dev/null || { echo "mpi_throughput.sh: mpirun not found (openmpi-bin)" >&2; exit 2; }
work=$(mktemp -d "${TMPDIR:-/tmp}/hrsg-mpi-throughput.XXXXXX")
trap 'rm -rf "$work"' EXIT
days=$(awk -v n="$scripts" -v s="$script_s" 'BEGIN { printf "%.6f", n * s / 86400 }')
echo "mpi_throughput: campaign --scripts $scripts --script-s $script_s ($days simulated days), $(nproc) cores, $(git -C "$(dirname "$0")/.." rev-parse --short HEAD 2>/dev/null || echo '?')"
median() { sort -g | awk '{ a[NR] = $1 } END { print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2 }'; }
declare -A rate
for n in 1 2; do
  : >"$work/rates"
  for r in $(seq 1 "$reps"); do
    out=$work/n$n-$r
    t0=$(date +%s.%N)
    OMP_NUM_THREADS=1 mpirun --allow-run-as-root --oversubscribe --bind-to none -n "$n" "$hrsg" campaign \
      --scripts "$scripts" --script-s "$script_s" --stall-ms 0 --threads 1 --quiet --out "$out" >/dev/null 2>"$work/err" ||
      { cat "$work/err" >&2; echo "mpi_throughput.sh: the campaign failed at N = $n" >&2; exit 2; }
    t1=$(date +%s.%N)
    wall=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.3f", b - a }')
    d=$(awk -v d="$days" -v w="$wall" 'BEGIN { printf "%.5f", d / w }')
    imb=$(sed -n 's/.*"load_imbalance": \([^,]*\).*/\1/p' "$out/accounting.json")
    echo "  N = $n, run $r: $wall s wall, $d simulated days/s, load imbalance $imb"
    echo "$d" >>"$work/rates"
  done
  rate[$n]=$(median <"$work/rates")
done
eff=$(awk -v a="${rate[1]}" -v b="${rate[2]}" 'BEGIN { printf "%.2f", b / (2 * a) }')
echo "mpi_throughput: median of $reps: N = 1 ${rate[1]} simulated days/s, N = 2 ${rate[2]} simulated days/s; parallel efficiency $eff"
