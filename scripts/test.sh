#!/usr/bin/env bash
# README command 2: set up, build, and run every Boost.Test suite through ctest.
# In CI (CI=true) or with CELLRAD_EXTENDED_TESTS=1 it also builds and runs the suites under
# AddressSanitizer + UBSan (scripts/sanitize.sh, build-asan/) and runs each reader's libFuzzer
# target (and the CLI's) for FUZZ_SECONDS (default 120) seconds (scripts/fuzz.sh, build-fuzz/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
ctest --test-dir build --output-on-failure --timeout 1200 "$@"

if [ "${CI:-}" = "true" ] || [ "${CELLRAD_EXTENDED_TESTS:-0}" = "1" ]; then
  missing=()
  for p in clang-14 libclang-rt-14-dev; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}" ||
      { $SUDO apt-get update && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"; }
  fi
  bash scripts/sanitize.sh
  FUZZ_SECONDS=${FUZZ_SECONDS:-120} bash scripts/fuzz.sh
fi
