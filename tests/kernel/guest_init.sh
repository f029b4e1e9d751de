#!/bin/busybox sh
# /init of the kernel-test initramfs: load vivid (and vimc), fake the udev data
# libcamera needs, run each test under a timeout scaled by how slow the guest runs
# at that moment, print a start line (read by the host's watchdog) and one result
# line per test on the serial console, power off.
/bin/busybox --install -s /bin
export PATH=/bin:/sbin
mkdir -p /proc /sys /dev /run /tmp
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
mount -t tmpfs tmpfs /run
mount -t tmpfs tmpfs /tmp
echo "CALIBD-KTEST-BOOT $(uname -r)"

# vivid: two instances, as two cameras of a rig: 0 with every node type (capture,
# output for the loopback, vbi, radio, sdr, meta), 1 with a video capture node only.
VIVID_PARAMS="n_devs=2 node_types=0xe1d3d,0x1"
load() { # $1: order file
	[ -f "$1" ] || return 1
	for m in $(cat "$1"); do
		params=""
		[ "$m" = vivid.ko ] && params="$VIVID_PARAMS"
		insmod "/lib/modules/$m" $params >/tmp/insmod.log 2>&1 ||
			grep -q "File exists" /tmp/insmod.log || { echo "CALIBD-KTEST-NOTE insmod $m: $(cat /tmp/insmod.log)"; return 1; }
	done
}
load /lib/modules/order-vivid || echo "CALIBD-KTEST-NOTE vivid did not load"
VIMC_REASON=""
if [ -f /lib/modules/order-vimc ]; then
	load /lib/modules/order-vimc || VIMC_REASON="vimc did not load"
else
	VIMC_REASON="$(cat /lib/modules/vimc-missing 2>/dev/null || echo 'vimc not built')"
fi
sleep 1

# libcamera only considers devices udev has recorded; there is no udevd here.
mkdir -p /run/udev/data
for d in /sys/dev/char/*; do echo "I:1" > "/run/udev/data/c${d##*/}"; done

export LD_LIBRARY_PATH=/lib/x86_64-linux-gnu
export LIBCAMERA_LOG_LEVELS='*:WARN'
export HOME=/tmp
export CALIBD_TEST_DATA=/data
TIMEOUT=$(cat /test-timeout 2>/dev/null || echo 120)

for t in $(cat /tests.txt); do
	case "$t" in
	libcamera_*)
		if [ -n "$VIMC_REASON" ]; then
			echo "CALIBD-KTEST $t SKIP $VIMC_REASON"
			continue
		fi ;;
	esac
	# How starved this guest is right now (a fixed workload against an idle guest's
	# time): the test's time limits, and this timeout, grow by that factor.
	speed=$(/bin/calibd_ktest speed 2>/dev/null)
	scale=$(echo "$speed" | awk '{ s = $2 } END { print (s >= 1) ? s : 1 }')
	limit=$(awk -v t="$TIMEOUT" -v s="$scale" 'BEGIN {printf "%d", t * s + 0.5}')
	export CALIBD_KTEST_TIME_SCALE="$scale"
	echo "CALIBD-KTEST-START $t $limit workload ${speed%% *} ms, time x$scale"
	start=$(date +%s)
	case "$t" in
	bench_capture_replay) timeout -s KILL "$limit" /bin/bench_capture --benchmark_min_time=0.2 >/tmp/$t.log 2>&1 ;;
	*) timeout -s KILL "$limit" /bin/calibd_ktest "$t" /data/opencv-left >/tmp/$t.log 2>&1 ;;
	esac
	rc=$?
	secs=$(( $(date +%s) - start ))
	sed 's/^/  | /' /tmp/$t.log | tail -n 60
	detail=$(grep '^DETAIL: ' /tmp/$t.log | tail -n 1 | cut -c9-)
	if [ "$t" = bench_capture_replay ]; then # "name real cpu iterations" per benchmark
		detail="guest (TCG) per frame: $(awk '/^BM_/{printf "%s %s %s cpu; ", $1, $4, $5}' /tmp/$t.log)"
	fi
	case $rc in
	0) status=PASS ;;
	77) status=SKIP ;;
	137) status=FAIL; detail="killed after ${limit}s (${TIMEOUT}s x$scale); $detail" ;;
	*) status=FAIL; detail="exit $rc; $detail" ;;
	esac
	[ -n "$detail" ] || detail="$(tail -n 1 /tmp/$t.log)"
	echo "CALIBD-KTEST $t $status ${secs}s (time x$scale) $detail"
done
echo "CALIBD-KTEST-DONE"
sync
poweroff -f
