#!/usr/bin/env bash
# Builds the fuzz targets with clang (libFuzzer + ASan + UBSan) and runs each one
# for SECONDS (default 60). Fails on the first crash, leak or timeout; the input
# that caused it is left in build-fuzz/artifacts/ — add it to
# tests/fuzz/regressions/<target>/ with the fix.
#   scripts/fuzz.sh [SECONDS] [TARGET...]     targets: journal intrinsics config protocol dispatch image
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(journal intrinsics config protocol dispatch image)

scripts/setup.sh
# Line tables only (-g1): a crash's stack still names file and line, and the build is
# about a tenth faster than with full debug info.
CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" \
  -DCALIBD_FUZZ=ON -DCALIBD_SANITIZE=address,undefined -DCALIBD_WERROR=OFF -DCALIBD_BUILD_BENCH=OFF >/dev/null
cmake --build build-fuzz -j2 --target "${targets[@]/#/fuzz_}"

mkdir -p build-fuzz/artifacts
# One target's run; its verdict goes to build-fuzz/fuzz_TARGET.status.
fuzz_one() {
  local t=$1 work=build-fuzz/corpus/$1 log=build-fuzz/fuzz_$1.log
  mkdir -p "$work"
  cp -n tests/fuzz/corpus/$t/* "$work/" 2>/dev/null || true
  if ASAN_OPTIONS=detect_leaks=1 ./build-fuzz/tests/fuzz/fuzz_$t -max_total_time="$secs" -timeout=10 \
       -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 \
       -artifact_prefix="build-fuzz/artifacts/$t-" "$work" >"$log" 2>&1; then
    echo ok >"build-fuzz/fuzz_$t.status"
  else
    echo failed >"build-fuzz/fuzz_$t.status"
  fi
}

# Each libFuzzer run takes one core: as many run at once as there are cores, each
# for SECONDS, so the step takes SECONDS per round instead of per target.
jobs_at_once=$(nproc 2>/dev/null || echo 1)
running=0
for t in "${targets[@]}"; do
  echo "fuzz_$t: ${secs}s"
  rm -f "build-fuzz/fuzz_$t.status"
  fuzz_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs_at_once" ]; then
    wait -n || true
    running=$((running - 1))
  fi
done
wait || true

status=0
for t in "${targets[@]}"; do
  log=build-fuzz/fuzz_$t.log
  if [ "$(cat "build-fuzz/fuzz_$t.status" 2>/dev/null)" = ok ]; then
    execs=$(grep -m1 'stat::number_of_executed_units' "$log" | awk '{print $2}')
    echo "fuzz_$t: ok, ${execs:-?} executions, 0 crashes"
  else
    echo "fuzz_$t: FAILED — see $log and build-fuzz/artifacts/"
    tail -n 40 "$log"
    status=1
  fi
done
exit $status
