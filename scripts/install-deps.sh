#!/usr/bin/env bash
# Installs the Debian 12 packages hrsg-ftc needs (as root), skipping those
# already present so a warm machine pays nothing.
set -euo pipefail
packages=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libsundials-dev libnlopt-cxx-dev
  libtomlplusplus-dev libcli11-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libssl-dev  # OpenSSL EVP: the run manifest's SHA-256
  gnuplot-nox chromium libpng-dev  # hrsg report: figures; its browser test (docs/report.md)
  libmodbus-dev  # live/: the read-only Modbus TCP source of hrsg shadow, the server of hrsg serve (docs/live.md)
  python3-pymodbus python3-serial python3-serial-asyncio  # tests/live/modbus_test_server.py (pymodbus 3.0.0rc1)
  clang libclang-rt-14-dev libomp-14-dev  # scripts/fuzz.sh: libFuzzer + ASan/UBSan runtimes, OpenMP for clang
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then echo "install-deps: run as root (apt-get)" >&2; exit 1; fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
