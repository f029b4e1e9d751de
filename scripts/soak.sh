#!/usr/bin/env bash
# Soak test: calibd with two looping replay cameras at 30 fps for MINUTES
# (default 10) under a status poller and a connect/disconnect client; prints
# RSS/fd at start and end and the status round-trip median and p99, and fails
# on fd growth, RSS growth after warm-up, an error line in the log, or a crash.
#   scripts/soak.sh [MINUTES] [-- extra soak.py options]
# The daemon binary: $CALIBD, else $BUILD_DIR/daemon/calibd, else build/daemon/calibd.
set -euo pipefail
cd "$(dirname "$0")/.."

minutes=10
if [ $# -gt 0 ] && [ "$1" != "--" ]; then
  minutes=$1
  shift
fi
[ "${1:-}" = "--" ] && shift
case "$minutes" in
  ''|*[!0-9.]*) echo "usage: $0 [MINUTES] [-- soak.py options]" >&2; exit 2 ;;
esac

calibd=${CALIBD:-${BUILD_DIR:-build}/daemon/calibd}
if [ ! -x "$calibd" ]; then
  echo "no calibd at $calibd (build it, or set CALIBD or BUILD_DIR)" >&2
  exit 2
fi
seconds=$(python3 -c "import sys; print(float(sys.argv[1]) * 60)" "$minutes")
exec python3 tests/faults/soak.py --calibd "$calibd" --data tests/data/opencv-left \
  --seconds "$seconds" "$@"
