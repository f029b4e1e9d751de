#!/usr/bin/env bash
# Runs calibd's driver tests against the kernel's virtual cameras: boots Debian's
# own kernel under qemu (TCG) with an initramfs holding busybox, vivid and an
# out-of-tree vimc, the test binaries with their ldd closure, libcamera's IPA
# files and the test data; collects one result line per test from the serial
# console into a result file.
#
# Where qemu cannot run or the packages cannot be had, every test is written as
# SKIP with the reason (never PASS). Downloads and builds are cached under
# <build dir>/kernel-cache, so a second run only repacks and boots.
#
#   run_kernel_tests.sh --build-dir DIR --results FILE --ktest BIN --data DIR
#                       --tests "t1 t2 ..." [--bench BIN] [--calibd BIN] [--source-dir DIR]
set -uo pipefail
export PATH="$PATH:/usr/sbin:/sbin"

BUILD="" RESULTS="" KTEST="" DATA="" TESTS="" BENCH="" CALIBD="" SRC_ROOT=""
while [ $# -gt 0 ]; do
	case "$1" in
	--build-dir) BUILD="$2"; shift 2 ;;
	--results) RESULTS="$2"; shift 2 ;;
	--ktest) KTEST="$2"; shift 2 ;;
	--bench) BENCH="$2"; shift 2 ;;
	--calibd) CALIBD="$2"; shift 2 ;;
	--data) DATA="$2"; shift 2 ;;
	--tests) TESTS="$2"; shift 2 ;;
	--source-dir) SRC_ROOT="$2"; shift 2 ;;
	*) echo "run_kernel_tests.sh: unknown argument $1" >&2; exit 2 ;;
	esac
done
[ -n "$BUILD" ] && [ -n "$RESULTS" ] && [ -n "$KTEST" ] && [ -n "$TESTS" ] || {
	echo "usage: run_kernel_tests.sh --build-dir DIR --results FILE --ktest BIN --data DIR --tests LIST" >&2
	exit 2
}
HERE="$(cd "$(dirname "$0")" && pwd)"
[ -n "$SRC_ROOT" ] || SRC_ROOT="$(cd "$HERE/../.." && pwd)"
CACHE="$BUILD/kernel-cache"
mkdir -p "$CACHE/debs" "$(dirname "$RESULTS")"
rm -f "$RESULTS"
QEMU="${CALIBD_KTEST_QEMU:-qemu-system-x86_64}"
# Time limits: the guest scales each test's TEST_TIMEOUT by how slow it runs at
# that moment and says so on a start line; the host stops qemu only when the guest
# does not reach /init within BOOT_TIMEOUT or a test outlives its announced limit
# by a minute, so a starved emulator takes longer instead of failing.
BOOT_TIMEOUT="${CALIBD_KTEST_BOOT_TIMEOUT:-300}"
TEST_TIMEOUT="${CALIBD_KTEST_TEST_TIMEOUT:-150}"

log() { echo "kernel-tests: $*" >&2; }
write_all() { # status reason
	local t
	{ for t in $TESTS; do echo "CALIBD-KTEST $t $1 $2"; done; } > "$RESULTS.tmp" && mv "$RESULTS.tmp" "$RESULTS"
}
skip_all() { log "SKIP: $*"; write_all SKIP "$*"; exit 0; }

as_root() {
	if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then sudo -n "$@"; else return 1; fi
}

# 1. Tools (installed through the project's setup script when missing).
have_tools() {
	command -v "$QEMU" >/dev/null && [ -x /bin/busybox ] && command -v cpio >/dev/null &&
		command -v depmod >/dev/null && command -v modprobe >/dev/null && command -v xz >/dev/null &&
		command -v apt-get >/dev/null && command -v dpkg-deb >/dev/null &&
		! ldd /bin/busybox >/dev/null 2>&1
}
if ! have_tools; then
	log "installing the kernel-test packages"
	CALIBD_KERNEL_TESTS=1 as_root "$SRC_ROOT/scripts/setup.sh" >&2 || true
	have_tools || skip_all "qemu-system-x86/busybox-static/cpio/kmod/xz-utils not installed and cannot be installed here"
fi

# 2. The kernel ABI linux-image-amd64 points at now (remembered for offline reruns).
ABI_PKG=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
if [ -n "$ABI_PKG" ]; then
	VERSION=$(apt-cache show --no-all-versions "$ABI_PKG" 2>/dev/null | awk '/^Version:/{print $2; exit}')
	echo "$ABI_PKG $VERSION" > "$CACHE/abi"
elif [ -f "$CACHE/abi" ]; then
	read -r ABI_PKG VERSION < "$CACHE/abi"
fi
[ -n "$ABI_PKG" ] && [ -n "${VERSION:-}" ] || skip_all "cannot find Debian's current kernel package (apt-cache depends linux-image-amd64)"
ABI=${ABI_PKG#linux-image-}          # 6.1.0-58-amd64
SERIES=$(echo "$ABI" | cut -d. -f1-2) # 6.1
KDIR="$CACHE/$ABI"
mkdir -p "$KDIR"
log "kernel $ABI ($VERSION)"

fetch() { # package=version -> path of the .deb in the cache
	local pkg="${1%%=*}" deb
	deb=$(ls "$CACHE/debs/${pkg}_"*.deb 2>/dev/null | head -n 1)
	if [ -z "$deb" ]; then
		(cd "$CACHE/debs" && apt-get download -q "$1" >&2) || return 1
		deb=$(ls "$CACHE/debs/${pkg}_"*.deb 2>/dev/null | head -n 1)
	fi
	[ -n "$deb" ] && echo "$deb"
}

# 3. Kernel image and modules.
ROOT="$KDIR/root"
VMLINUZ="$ROOT/boot/vmlinuz-$ABI"
if [ ! -f "$VMLINUZ" ] || [ ! -f "$ROOT/lib/modules/$ABI/modules.dep" ]; then
	deb=$(fetch "$ABI_PKG=$VERSION") || skip_all "cannot download $ABI_PKG=$VERSION"
	rm -rf "$ROOT" && mkdir -p "$ROOT"
	dpkg-deb -x "$deb" "$ROOT" || skip_all "cannot unpack $deb"
	depmod -b "$ROOT" "$ABI" || skip_all "depmod failed on $ABI"
fi

# 4. vimc: not built in Debian's kernels; build it out of tree against matching headers.
VIMC="$KDIR/vimc/vimc.ko"
VIMC_MISSING=""
if [ ! -f "$VIMC" ]; then
	HEADERS="/usr/src/linux-headers-$ABI"
	if [ ! -d "$HEADERS" ]; then
		log "installing linux-headers-$ABI"
		as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
			"linux-headers-$ABI=$VERSION" >&2 || true
	fi
	SRCDIR="$KDIR/linux-source-$SERIES/drivers/media/test-drivers/vimc"
	if [ ! -d "$HEADERS" ]; then
		VIMC_MISSING="linux-headers-$ABI not installed and cannot be installed here"
	elif [ ! -f "$SRCDIR/Makefile" ] && ! {
		deb=$(fetch "linux-source-$SERIES=$VERSION") &&
			dpkg-deb --fsys-tarfile "$deb" | tar -xO "./usr/src/linux-source-$SERIES.tar.xz" |
			tar -xJ -C "$KDIR" "linux-source-$SERIES/drivers/media/test-drivers/vimc"
	}; then
		VIMC_MISSING="cannot get linux-source-$SERIES=$VERSION"
	elif ! make -s -C "$HEADERS" M="$SRCDIR" CONFIG_VIDEO_VIMC=m modules >"$KDIR/vimc-build.log" 2>&1; then
		VIMC_MISSING="vimc build failed (see $KDIR/vimc-build.log)"
	else
		mkdir -p "$KDIR/vimc" && cp "$SRCDIR/vimc.ko" "$VIMC"
	fi
	[ -z "$VIMC_MISSING" ] || log "vimc unavailable: $VIMC_MISSING"
fi

# 5. The initramfs.
STAGE="$BUILD/kernel-initramfs"
rm -rf "$STAGE"
mkdir -p "$STAGE"/{bin,sbin,dev,proc,sys,run,tmp,etc,data,lib/modules,lib/x86_64-linux-gnu,lib64}
cp /bin/busybox "$STAGE/bin/busybox"
cp "$HERE/guest_init.sh" "$STAGE/init" && chmod +x "$STAGE/init"
echo "$TESTS" | tr ' ' '\n' | sed '/^$/d' > "$STAGE/tests.txt"
echo "$TEST_TIMEOUT" > "$STAGE/test-timeout"

MODDIR="$ROOT/lib/modules/$ABI"
stage_modules() { # order-file module-name-or-path...
	local order="$1"; shift
	local m path
	: > "$STAGE/lib/modules/$order"
	for m in "$@"; do
		for path in $(modprobe -d "$ROOT" -S "$ABI" --show-depends "$m" 2>/dev/null | awk '$1=="insmod"{print $2}'); do
			cp -n "$path" "$STAGE/lib/modules/" && grep -qx "$(basename "$path")" "$STAGE/lib/modules/$order" ||
				echo "$(basename "$path")" >> "$STAGE/lib/modules/$order"
		done
	done
}
stage_modules order-vivid vivid
[ -s "$STAGE/lib/modules/order-vivid" ] || skip_all "vivid is not in $ABI's modules"
if [ -f "$VIMC" ]; then
	deps=$(modinfo -F depends "$VIMC" | tr ',' ' ')
	stage_modules order-vimc $deps
	cp "$VIMC" "$STAGE/lib/modules/vimc.ko" && echo vimc.ko >> "$STAGE/lib/modules/order-vimc"
else
	echo "${VIMC_MISSING:-vimc not built}" > "$STAGE/lib/modules/vimc-missing"
fi

# Binaries, libcamera's IPA modules and proxies, and everything they link.
LIBDIR=/usr/lib/x86_64-linux-gnu
bins=("$KTEST")
[ -n "$BENCH" ] && [ -x "$BENCH" ] && bins+=("$BENCH")
[ -n "$CALIBD" ] && [ -x "$CALIBD" ] && bins+=("$CALIBD")
# Without their debug info: the initramfs is packed, loaded and unpacked on every run.
for b in "${bins[@]}"; do strip --strip-debug -o "$STAGE/bin/$(basename "$b")" "$b" 2>/dev/null || cp "$b" "$STAGE/bin/"; done
closure=("${bins[@]}")
if [ -d "$LIBDIR/libcamera" ]; then
	mkdir -p "$STAGE$LIBDIR"
	cp -a "$LIBDIR/libcamera" "$STAGE$LIBDIR/"
	for f in "$LIBDIR"/libcamera/*.so; do [ -f "$f" ] && closure+=("$f"); done
	[ -d /usr/share/libcamera ] && mkdir -p "$STAGE/usr/share" && cp -a /usr/share/libcamera "$STAGE/usr/share/"
	if [ -d /usr/libexec/libcamera ]; then
		mkdir -p "$STAGE/usr/libexec" && cp -a /usr/libexec/libcamera "$STAGE/usr/libexec/"
		for f in /usr/libexec/libcamera/*; do [ -f "$f" ] && closure+=("$f"); done
	fi
fi
ldd "${closure[@]}" 2>/dev/null | awk '/=> \//{print $3} /^\t\/lib64/{print $1}' | sort -u | while read -r lib; do
	cp -Ln "$lib" "$STAGE/lib/x86_64-linux-gnu/" 2>/dev/null
done
cp -L /lib64/ld-linux-x86-64.so.2 "$STAGE/lib64/"
if [ -n "$DATA" ] && [ -d "$DATA" ]; then
	mkdir -p "$STAGE/data/opencv-left" && cp "$DATA"/*.jpg "$STAGE/data/opencv-left/"
fi

INITRD="$BUILD/kernel-initramfs.cpio"
(cd "$STAGE" && find . -print0 | cpio --null -o -H newc --quiet) > "$INITRD" ||
	skip_all "cannot pack the initramfs"
log "initramfs $(du -h "$INITRD" | cut -f1)"

# Stops qemu (pid $1, started at $2) when the guest is stuck: no /init within
# BOOT_TIMEOUT, or a test running past the limit its start line announced (+60 s).
watch_guest() {
	local pid="$1" deadline=$(( $2 + BOOT_TIMEOUT )) seen="" line now limit
	while kill -0 "$pid" 2>/dev/null; do
		sleep 1
		now=$(date +%s)
		line=$(tr -d '\r' < "$LOG" | grep -a -o -E 'CALIBD-KTEST-(BOOT|START|DONE).*' | tail -n 1)
		if [ -n "$line" ] && [ "$line" != "$seen" ]; then
			seen="$line"
			log "+$(( now - $2 )) s: ${line#CALIBD-KTEST-}"
			case "$line" in
			CALIBD-KTEST-START*) limit=$(echo "$line" | awk '{ print $3 }'); deadline=$(( now + ${limit:-0} + 60 )) ;;
			CALIBD-KTEST-DONE*) deadline=$(( now + 60 )) ;;
			esac
		fi
		if [ "$now" -gt "$deadline" ]; then
			log "guest stuck (last: ${seen:-no start line}); stopping qemu"
			kill "$pid" 2>/dev/null
			sleep 5
			kill -9 "$pid" 2>/dev/null
			return
		fi
	done
}

# 6. Boot. TCG only: KVM is not usable on these machines.
LOG="$BUILD/kernel-console.log"
log "booting under qemu (console log: $LOG)"
started=$(date +%s)
"$QEMU" -accel tcg -m 3072 -smp 1 -nographic -no-reboot \
	-kernel "$VMLINUZ" -initrd "$INITRD" \
	-append "console=ttyS0 panic=-1 quiet loglevel=3 rdinit=/init" </dev/null >"$LOG" 2>&1 &
qpid=$!
trap 'kill "$qpid" 2>/dev/null' EXIT
watch_guest "$qpid" "$started"
wait "$qpid"
qrc=$?
log "qemu exited $qrc after $(( $(date +%s) - started )) s"

# 7. Results.
if ! grep -q "CALIBD-KTEST-BOOT" "$LOG"; then
	reason="qemu did not boot the kernel (exit $qrc): $(tr -d '\r' < "$LOG" | tail -n 3 | tr '\n' ' ' | cut -c1-300)"
	skip_all "$reason"
fi
tr -d '\r' < "$LOG" | grep -E '^CALIBD-KTEST [a-z0-9_]+ (PASS|FAIL|SKIP)' > "$RESULTS.tmp"
for t in $TESTS; do
	grep -qE "^CALIBD-KTEST $t " "$RESULTS.tmp" ||
		echo "CALIBD-KTEST $t FAIL no result: guest stopped early (qemu exit $qrc; see $LOG)" >> "$RESULTS.tmp"
done
mv "$RESULTS.tmp" "$RESULTS"
cat "$RESULTS" >&2
exit 0
