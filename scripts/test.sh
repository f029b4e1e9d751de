#!/usr/bin/env bash
# Set-up, configure, build and run every test.
#   scripts/test.sh            the default build (RelWithDebInfo, -Werror) and the whole suite
#   scripts/test.sh --asan     the ASan+UBSan build and the suite without the kernel tests
#   scripts/test.sh --tsan     the TSan build and the threaded tests
# Extra arguments after -- go to ctest (e.g. -- -L unit).
set -euo pipefail
cd "$(dirname "$0")/.."

preset=default
case "${1:-}" in
  --asan) preset=asan; shift ;;
  --tsan) preset=tsan; shift ;;
esac
[ "${1:-}" = "--" ] && shift

scripts/setup.sh
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset"

ctest_args=(--preset "$preset" --output-on-failure)
case "$preset" in
  asan) ctest_args+=(-LE kernel) ;;
  tsan) ctest_args+=(-L "unit|system|cli") ;;
esac
ctest "${ctest_args[@]}" "$@"
