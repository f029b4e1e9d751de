#!/usr/bin/env bash
# Set-up, build calibd, and calibrate once on the bundled recorded images (no camera).
# Prints the result and writes out/opencv-left.yaml.
set -euo pipefail
cd "$(dirname "$0")/.."
CALIBD_KERNEL_TESTS=0 scripts/setup.sh
cmake --preset default >/dev/null
cmake --build --preset default --target calibd >/dev/null
mkdir -p out
build/daemon/calibd --once \
  --source replay:tests/data/opencv-left \
  --pattern chessboard:9x6:0.025 \
  --output out/opencv-left.yaml "$@"
echo
cat out/opencv-left.yaml
