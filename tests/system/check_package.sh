#!/bin/sh
# Builds the Debian package with cpack and checks what it contains.
# Usage: check_package.sh BUILD_DIR INSTALL_PREFIX
set -eu
build=$1
prefix=$2
out=$(mktemp -d /tmp/calibd-pkg-XXXXXX)
trap 'rm -rf "$out"' EXIT

fail() { echo "check_package: $*" >&2; exit 1; }

(cd "$build" && cpack -G DEB -B "$out" >"$out/cpack.log" 2>&1) || { cat "$out/cpack.log" >&2; fail "cpack failed"; }
deb=$(ls "$out"/*.deb 2>/dev/null | head -n1)
[ -n "$deb" ] || fail "no .deb produced"

dpkg-deb -c "$deb" >"$out/contents"
for f in "$prefix/bin/calibd" "$prefix/bin/calibctl" \
	"$prefix/lib/systemd/system/calibd.service" "$prefix/lib/systemd/system/calibd.socket" \
	"$prefix/lib/sysusers.d/calibd.conf" "$prefix/lib/tmpfiles.d/calibd.conf" \
	"/etc/calibd/calibd.yaml"; do
	grep -q " \.$f\$" "$out/contents" || fail "package lacks $f"
done

dpkg-deb -f "$deb" Depends >"$out/depends"
grep -q "libc6" "$out/depends" || fail "Depends lacks the shared-library dependencies: $(cat "$out/depends")"
grep -q "init-system-helpers" "$out/depends" || fail "Depends lacks init-system-helpers"

dpkg-deb -e "$deb" "$out/control"
[ -x "$out/control/postinst" ] || fail "no executable postinst"
grep -q "systemd-sysusers" "$out/control/postinst" || fail "postinst does not create the user"
grep -q "systemd-tmpfiles" "$out/control/postinst" || fail "postinst does not create the directories"
grep -q "deb-systemd-helper enable" "$out/control/postinst" || fail "postinst does not enable the units"
if grep -Eq "deb-systemd-invoke +(start|restart)|systemctl +(start|restart)" "$out/control/postinst"; then
	fail "postinst starts the service"
fi
grep -qx "/etc/calibd/calibd.yaml" "$out/control/conffiles" || fail "calibd.yaml is not a conffile"

dpkg-deb -x "$deb" "$out/root"
grep -q "^ExecStart=$prefix/bin/calibd " "$out/root$prefix/lib/systemd/system/calibd.service" ||
	fail "the packaged unit does not start $prefix/bin/calibd"
# calibctl must not pull in the calibration stack.
if ldd "$out/root$prefix/bin/calibctl" | grep -Eq "libopencv|libceres"; then
	fail "calibctl links OpenCV or Ceres"
fi
echo "package ok: $(basename "$deb") ($(wc -l <"$out/contents") entries)"
