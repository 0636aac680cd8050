#!/usr/bin/env bash
# The LSTM window side by side with PyTorch, in one invocation: batch-1
# inference of one 30-step window of the paper's network (4 -> 50 -> 25 -> 3,
# float64, one thread), by bench/lstm_bench (BM_LstmInferBatch1/30) and by
# bench/lstm_torch_reference.py, each the median of its repetitions, and the
# tuner's per-step cost of the same window (BM_LstmStreamPush/30); prints
# each (CPU and wall time) and the ratios PyTorch / C++.
#
# Usage: bench/lstm_vs_torch.sh [BUILD_DIR] [REPETITIONS]
#   BUILD_DIR    a build with -DHRSG_BUILD_BENCH=ON (default: build)
#   REPETITIONS  per side (default 5)
# Needs Debian's python3-torch (PyTorch 1.13); run by hand, not in CI.
# Exit status: 0, 2 if the benchmark or PyTorch is missing or a side fails.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
reps=${2:-5}
bench=$build/bench/lstm_bench
[ -x "$bench" ] || { echo "lstm_vs_torch.sh: $bench not built (configure with -DHRSG_BUILD_BENCH=ON)" >&2; exit 2; }
/usr/bin/python3 -c 'import torch' 2>/dev/null || { echo "lstm_vs_torch.sh: python3-torch is not installed" >&2; exit 2; }

cpp_json=$(mktemp "${TMPDIR:-/tmp}/lstm_vs_torch.XXXXXX")
trap 'rm -f "$cpp_json"' EXIT
"$bench" --benchmark_filter='BM_LstmInferBatch1/30$|BM_LstmStreamPush/30$' --benchmark_repetitions="$reps" \
  --benchmark_report_aggregates_only=true --benchmark_format=json >"$cpp_json" ||
  { echo "lstm_vs_torch.sh: $bench failed" >&2; exit 2; }
torch_out=$(/usr/bin/python3 "$root/bench/lstm_torch_reference.py" --repetitions "$reps") ||
  { echo "lstm_vs_torch.sh: lstm_torch_reference.py failed" >&2; exit 2; }

/usr/bin/python3 - "$cpp_json" "$torch_out" <<'PY' || { echo "lstm_vs_torch.sh: the summary failed (a benchmark or the PyTorch output missing)" >&2; exit 2; }
import json, re, sys
runs = json.load(open(sys.argv[1]))["benchmarks"]
def median(name):
    b = next(b for b in runs if b.get("aggregate_name") == "median" and b["run_name"] == name)
    scale = {"ns": 1e-3, "us": 1.0, "ms": 1e3}[b["time_unit"]]
    return b["cpu_time"] * scale, b["real_time"] * scale
cpp_cpu, cpp_wall = median("BM_LstmInferBatch1/30")
stream_cpu, stream_wall = median("BM_LstmStreamPush/30")
text = sys.argv[2]
torch_wall = float(re.search(r"30-step window: median ([0-9.]+) us", text).group(1))
torch_cpu = float(re.search(r"thread CPU time: median ([0-9.]+) us", text).group(1))
print(text.splitlines()[0])
print(f"batch-1 inference, 30-step window, medians:")
print(f"  C++ (BM_LstmInferBatch1/30)  CPU {cpp_cpu:8.1f} us   wall {cpp_wall:8.1f} us")
print(f"  PyTorch                      CPU {torch_cpu:8.1f} us   wall {torch_wall:8.1f} us")
print(f"  ratio PyTorch / C++          CPU {torch_cpu / cpp_cpu:8.1f} x    wall {torch_wall / cpp_wall:8.1f} x")
print("per control step (the window completed by one more sample, bit for bit the same output):")
print(f"  C++ (BM_LstmStreamPush/30)   CPU {stream_cpu:8.1f} us   wall {stream_wall:8.1f} us")
print(f"  ratio PyTorch / C++          CPU {torch_cpu / stream_cpu:8.1f} x    wall {torch_wall / stream_wall:8.1f} x")
PY
