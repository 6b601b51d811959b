#!/usr/bin/env bash
# Builds one libFuzzer target per reader (tests/fuzz: OBJ, OFF, PLY, STL, JSON scene files; each
# also runs the triage on what it accepts) and one for the command line (cli: every subcommand's
# options parsed with their validators) with clang and -fsanitize=fuzzer,address,undefined in
# build-fuzz/, then runs each for FUZZ_SECONDS seconds (default 120), as many at once as there
# are cores, from its corpus (tests/fuzz/corpus/<target>, kept in the repository; new inputs go
# to build-fuzz/corpus/<target>; `FUZZ_MERGE=1` merges them back into the repository's corpus).
# Exits non-zero on any crash, leak, timeout (> 10 s per input) or sanitizer report; the input
# that caused it is in build-fuzz/artifacts/. Usage: scripts/fuzz.sh [target ...]   (default: all six)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${FUZZ_SECONDS:-120}
readers=("$@")
[ ${#readers[@]} -eq 0 ] && readers=(obj off ply stl json cli)

cxx=$(command -v clang++-14 || command -v clang++ || true)
if [ -z "$cxx" ]; then
  echo "fuzz.sh: clang++ not found (Debian: apt-get install clang-14 libclang-rt-14-dev)" >&2
  exit 2
fi
flags="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g"
if [ ! -f build-fuzz/build.ninja ]; then
  cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER="$cxx" \
    -DCMAKE_CXX_FLAGS="$flags" -DCELLRAD_FUZZ=ON >/dev/null
fi
targets=()
for r in "${readers[@]}"; do targets+=("fuzz_$r"); done
cmake --build build-fuzz --target "${targets[@]}"

mkdir -p build-fuzz/artifacts
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
fuzz_one() {  # runs one target; its summary line goes to build-fuzz/fuzz_$1.summary
  local r=$1 start
  start=$(date +%s)
  mkdir -p "build-fuzz/corpus/$r"
  if ./build-fuzz/tests/fuzz/fuzz_$r -max_total_time="$seconds" -max_len=4096 -timeout=10 -rss_limit_mb=2048 \
      -artifact_prefix="build-fuzz/artifacts/$r-" -print_final_stats=1 \
      "build-fuzz/corpus/$r" "tests/fuzz/corpus/$r" 2> "build-fuzz/fuzz_$r.log"; then
    echo "fuzz_$r: $(grep -E "stat::number_of_executed_units|stat::peak_rss_mb" "build-fuzz/fuzz_$r.log" | tr '\n' ' ')($(( $(date +%s) - start )) s)" \
      > "build-fuzz/fuzz_$r.summary"
  else
    tail -40 "build-fuzz/fuzz_$r.log" > "build-fuzz/fuzz_$r.summary"
    echo "fuzz.sh: fuzz_$r FAILED (see build-fuzz/fuzz_$r.log)" >> "build-fuzz/fuzz_$r.summary"
    return 1
  fi
}
jobs_at_once=$(nproc)
failed=0
pids=()
names=()
for r in "${readers[@]}"; do
  echo "fuzz.sh: fuzz_$r for ${seconds}s"
  fuzz_one "$r" &
  pids+=($!)
  names+=("$r")
  if [ ${#pids[@]} -ge "$jobs_at_once" ]; then
    wait "${pids[0]}" || failed=1
    cat "build-fuzz/fuzz_${names[0]}.summary"
    pids=("${pids[@]:1}")
    names=("${names[@]:1}")
  fi
done
for k in "${!pids[@]}"; do
  wait "${pids[$k]}" || failed=1
  cat "build-fuzz/fuzz_${names[$k]}.summary"
done
[ "$failed" -eq 0 ] || { echo "fuzz.sh: a target failed (above)" >&2; exit 1; }
if [ "${FUZZ_MERGE:-0}" = "1" ]; then
  for r in "${readers[@]}"; do
    ./build-fuzz/tests/fuzz/fuzz_$r -merge=1 -max_len=4096 "tests/fuzz/corpus/$r" "build-fuzz/corpus/$r" 2>/dev/null
  done
fi
echo "fuzz.sh: no crash, leak or sanitizer report in ${#readers[@]} target(s)"
