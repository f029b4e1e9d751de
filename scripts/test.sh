#!/usr/bin/env bash
# Set-up, configure, build and run every test.
#   scripts/test.sh            the default build (RelWithDebInfo, -Werror) and the whole suite
#   scripts/test.sh --asan     the ASan+UBSan build and the suite but the kernel, gate, soak and synthetic tests
#   scripts/test.sh --tsan     the TSan build and the threaded tests (pipeline, system, cli, and the unit
#                              tests of the detector, the calibrator and the MJPEG decode thread: the
#                              pipeline's threads in-process and in calibd, the control server, the daemon;
#                              the preset compiles no other test);
#                              reports that are not calibd's are suppressed in tests/tsan.supp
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
slow_cli="OnceCli.ModelFlagFitsThatLensModel|OnceCli.AutoOnFewViewsNamesItsRule|OnceCli.WrongPatternSizeIsRefused|OnceRig.RealWideAnglePairBesideOpenCvsReference"
case "$preset" in
  # The kernel tests boot qemu with the default build's binaries; the rendered
  # 600-frame gate sequences are too slow instrumented; the soak's flat-RSS check
  # means nothing under ASan (its quarantine and shadow memory grow the RSS by
  # design; LeakSanitizer checks leaks at every exit instead). All three run in
  # the default build.
  # civetweb (Debian's build) answers a malformed request itself, on its workers' fixed
  # 100 KiB-class stack; instrumented, its vsnprintf overflows that stack, before any calibd
  # code runs: the garbage-over-HTTP test runs in the default build only.
  # web_streams waits for a stalled client's socket buffers to fill at the stream's frame
  # rate, several times slower instrumented (its counters matched under ASan and TSan; the
  # 120 s wait ran out): it runs in the default build.
  # The rendered sessions of the synthetic label (seconds each, minutes
  # instrumented: 670 s of the ASan run's 2160 s of tests) exercise the code the unit tests
  # run instrumented: the ASan preset builds none (CALIBD_SYNTHETIC_TESTS),
  # the default build runs them.
  # The four slowest command-line runs (whole calibrations of every model, of a real pair; 250 s
  # of the ASan run's tests, 250 s of TSan's) run in the default build: the same calibd paths
  # and threads run instrumented in the other command-line tests.
  asan) ctest_args=(--preset "$preset" --output-on-failure -LE "kernel|gate|soak"
                    -E "WebServerTest.GarbageGets4xxAndNothingReachesTheDaemon|^web_streams$|$slow_cli") ;;
  # TSan: the threaded tests. Of the unit tests, those whose code runs threads of its own
  # (the detector's searches, the solver's threads, the MJPEG decode thread), run after
  # these; the rest are single-threaded calibration math, which TSan only slows.
  # The run whose warning names the better lens model (50 s of TSan's tests) fits its views
  # with the other models too (suggestLensModel): the calibrator's solves, whose threads TSan
  # checks in the Calibrator tests, on the solver thread the other command-line runs use;
  # it runs in the default and ASan builds.
  tsan) ctest_args+=(-L "pipeline|system|cli"
                     -E "^web_streams$|$slow_cli|OnceCli.WarningsAreAboutTheCalibrationPrinted") ;;
esac
ctest "${ctest_args[@]}" "$@"
if [ "$preset" = tsan ]; then
  ctest --preset tsan --output-on-failure -L unit -R '^(Detector|Calibrator|MjpegDecodeThread)\.' "$@"
fi
