#!/usr/bin/env bash
# Configures and builds hrsg-ftc in Release into ./build (or $HRSG_BUILD_DIR).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${HRSG_BUILD_DIR:-$root/build}
jobs=${HRSG_JOBS:-$(nproc)}
# Ninja for a new build folder (its scheduler keeps both cores busy across the
# libraries and the 70 test executables); a folder configured earlier keeps
# its generator (CMake refuses to change it).
gen=()
[ -f "$build/CMakeCache.txt" ] || gen=(-G Ninja)
cmake -S "$root" -B "$build" "${gen[@]}" -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
cmake --build "$build" -j "$jobs"
