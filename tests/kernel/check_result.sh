#!/usr/bin/env bash
# One kernel ctest: reads the result file the kernel_suite fixture wrote and
# exits 0 (PASS), 77 (SKIP) or 1 (FAIL or no result).
set -u
results="$1" name="$2"
if [ ! -f "$results" ]; then
	echo "no result file $results (did kernel_suite run?)"
	exit 1
fi
line=$(grep -E "^CALIBD-KTEST $name " "$results" | tail -n 1)
if [ -z "$line" ]; then
	echo "no result for $name in $results"
	exit 1
fi
echo "$line"
status=$(echo "$line" | awk '{print $3}')
case "$status" in
PASS) exit 0 ;;
SKIP) exit 77 ;;
*) exit 1 ;;
esac
