#!/usr/bin/env python3
"""One calibd with N paced replay cameras: what each camera loses and what the
daemon costs. Every camera replays a rendered hand-held session
(render_hand_held: a 9x6 chessboard held at five poses and moved between them,
in view in every frame) as `replay:DIR?fps=30&loop=1`; all of them replay the
same frames at once, so their heavy frames coincide. After a warm-up the
counters are read over a window and printed per camera:

  delivered   frames the replay handed over (status frames.delivered)
  dropped     frames that missed their slot at the driver (source_counters.sequence_gaps)
  skipped     frames replaced in the latest-frame slot before detection took them
  detected    frames with the board found (of those processed)

and the daemon's CPU over the window ((utime + stime) / wall, from /proc/PID/stat,
also per thread group: replay, detection — the worker and the detector's search
threads —, solver, the rest) and its peak RSS (VmHWM).

    bench_daemon_cameras.py --calibd BIN --render BIN --frames DIR [--seconds 20]
                            [--warmup 2] [--runs 2x1280x720,4x1920x1080] [--format pgm]
                            [--detection-threads N[,M...]] [--repeat K]

--detection-threads writes `detection_threads: N` into the daemon's config (0: a
thread per camera; absent: the daemon's default, the machine's cores); with
several values each run is repeated with each of them in turn, and --repeat K
makes K such rounds, so that settings compared on a busy machine alternate
rather than meet different loads. The machine's load average is printed beside
each run, and a summary per setting at the end (medians over the rounds).

The frames are rendered once into --frames (one directory per size and format).
PGM by default: raw grey, as a camera's Y plane arrives, so that the figures are
calibd's and not an image decoder's (JPEG: --format jpg, the replay threads'
share shows what decoding costs).
"""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import calibd_process  # noqa: E402

PATTERN = "chessboard:9x6:0.025"
TICK = os.sysconf("SC_CLK_TCK")
GROUPS = (("replay", "calibd-replay"), ("detection", "calibd-detect"), ("solver", "calibd-solve"))


def frames_dir(a, width, height):
    d = os.path.join(a.frames, f"{width}x{height}-{a.format}")
    if not os.path.exists(os.path.join(d, "complete")):
        t0 = time.monotonic()
        subprocess.run([a.render, "--size", f"{width}x{height}", "--format", a.format, "--out", d], check=True)
        print(f"  (rendered in {time.monotonic() - t0:.0f} s)")
    return d


def thread_cpu(pid):
    """CPU seconds of the process, and by thread group (GROUPS; the rest is 'other')."""
    by = {name: 0 for name, _ in GROUPS}
    by["other"] = 0
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/stat") as f:
                text = f.read()
        except OSError:
            continue  # the thread ended meanwhile
        comm = text[text.index("(") + 1:text.rindex(")")]
        fields = text.rsplit(")", 1)[1].split()
        ticks = int(fields[11]) + int(fields[12])
        by[next((n for n, prefix in GROUPS if comm.startswith(prefix)), "other")] += ticks
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    total = int(fields[11]) + int(fields[12])  # the whole process, ended threads included
    return total / TICK, {k: v / TICK for k, v in by.items()}


def vm(pid, key):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024.0
    return 0.0


def snapshot(sock):
    """The cameras' status by name, and the daemon's detection threads."""
    reply = calibd_process.request(sock, {"v": 1, "cmd": "status"})
    return {c["name"]: c for c in reply["cameras"]}, reply.get("daemon", {}).get("detection", {})


def start_calibd(a, tmp, cameras, directory, threads=None):
    sock = os.path.join(tmp, "control.sock")
    cams = "".join(f"  - name: cam{i}\n    source: \"replay:{directory}?fps={a.fps}&loop=1\"\n"
                   f"    pattern: \"{PATTERN}\"\n" for i in range(cameras))
    cfg = os.path.join(tmp, "calibd.yaml")
    with open(cfg, "w") as f:
        pool = "" if threads is None else f"detection_threads: {threads}\n"
        f.write(f"socket: {sock}\nstate_dir: {tmp}/state\nlog_level: warn\n{pool}cameras:\n{cams}")
    env = dict(os.environ)
    for k in ("NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID", "LISTEN_FDS", "LISTEN_PID"):
        env.pop(k, None)
    log_path = os.path.join(tmp, "calibd.log")
    log = open(log_path, "ab")
    proc = subprocess.Popen([a.calibd, "--config", cfg], stdout=log, stderr=subprocess.STDOUT, env=env)
    tail = lambda: calibd_process.log_tail(log_path, 40)  # noqa: E731
    calibd_process.wait_until(lambda: calibd_process.connectable(proc, sock, tail), 30, what="the control socket")
    return proc, sock, log


def delta(after, before, *keys):
    a, b = after, before
    for k in keys:
        a, b = (a or {}).get(k, 0), (b or {}).get(k, 0)
    return (a or 0) - (b or 0)


def describe_pool(threads, p0, p1):
    if threads is None:
        setting = "detection_threads default"
    else:
        setting = f"detection_threads {threads}"
    if not p1 or not p1.get("threads"):
        return f"{setting}: a thread per camera"
    steps = p1.get("steps", 0) - p0.get("steps", 0)
    wait = (p1.get("wait_ms_total") or 0) - (p0.get("wait_ms_total") or 0)
    mean = f"{wait / steps:.1f} ms" if steps else "-"
    return (f"{setting}: {p1['threads']} shared thread(s), {p1.get('dedicated', 0)} dedicated, "
            f"{steps} steps, a frame waited {mean} for a thread on average")


def run(a, cameras, width, height, threads=None):
    directory = frames_dir(a, width, height)
    n_files = len([f for f in os.listdir(directory) if f.endswith("." + a.format)])
    tmp = tempfile.mkdtemp(prefix="calibd-bench-cams-")
    load = os.getloadavg()
    started = time.monotonic()
    proc, sock, log = start_calibd(a, tmp, cameras, directory, threads)
    try:
        time.sleep(a.warmup)
        (s0, p0), (c0, g0), t0 = snapshot(sock), thread_cpu(proc.pid), time.monotonic()
        time.sleep(a.seconds)
        (s1, p1), (c1, g1), t1 = snapshot(sock), thread_cpu(proc.pid), time.monotonic()
        hwm, rss = vm(proc.pid, "VmHWM"), vm(proc.pid, "VmRSS")
    finally:
        rc = calibd_process.terminate(proc, 15)
        log.close()
    wall = t1 - t0
    print(f"{cameras} x {width}x{height} at {a.fps} fps ({n_files} {a.format} frames, looping), "
          f"{wall:.1f} s after {a.warmup:.0f} s of warm-up; load average {load[0]:.2f} {load[1]:.2f} "
          f"at the start, {os.getloadavg()[0]:.2f} at the end:")
    print(f"  {describe_pool(threads, p0, p1)}")
    print(f"  {'camera':8} {'delivered':>9} {'fps':>6} {'dropped':>7} {'skipped':>8} {'processed':>9} "
          f"{'detected':>8} {'kept':>4} {'detect ms':>9}")
    worst_skip, drops = 0.0, 0
    for name in sorted(s1):
        c, b = s1[name], s0.get(name, {})
        delivered = delta(c, b, "frames", "delivered")
        dropped = delta(c, b, "source_counters", "sequence_gaps")
        skipped = delta(c, b, "frames", "skipped")
        processed = delta(c, b, "frames", "processed")
        detected = delta(c, b, "frames", "detected")
        skip_pct = 100.0 * skipped / delivered if delivered else 100.0
        worst_skip, drops = max(worst_skip, skip_pct), drops + dropped
        print(f"  {name:8} {delivered:9d} {delivered / wall:6.1f} {dropped:7d} {skipped:8d} ({skip_pct:4.1f} %) "
              f"{processed:9d} {detected:8d} {c['frames']['kept']:4d} {c['timing_ms']['detect_median']:9.1f}")
    cores = (c1 - c0) / wall
    parts = ", ".join(f"{k} {(g1[k] - g0.get(k, 0)) / wall:.2f}" for k in g1)
    print(f"  calibd CPU {cores:.2f} cores ({parts}); from its start, the first views' solves included, "
          f"{c1 / (t1 - started):.2f}")
    print(f"  peak RSS (VmHWM) {hwm:.0f} MiB, RSS at the end {rss:.0f} MiB")
    print(f"  worst camera: {worst_skip:.1f} % of its frames skipped by detection; {drops} dropped at the driver "
          f"in all; calibd exit {rc}")
    shutil.rmtree(tmp, ignore_errors=True)
    return drops, worst_skip, cores, hwm


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--calibd", required=True)
    ap.add_argument("--render", required=True)
    ap.add_argument("--frames", required=True, help="where the rendered frames are kept between runs")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--warmup", type=float, default=2.0)
    ap.add_argument("--fps", type=int, default=30)
    ap.add_argument("--format", choices=("jpg", "png", "pgm"), default="pgm")
    ap.add_argument("--runs", default="2x1280x720,4x1920x1080", help="CAMERASxWIDTHxHEIGHT, comma-separated")
    ap.add_argument("--detection-threads", default="",
                    help="detection_threads values, comma-separated (0: a thread per camera); run in turn")
    ap.add_argument("--repeat", type=int, default=1, help="rounds of the settings, alternating")
    a = ap.parse_args()
    settings = [int(x) for x in a.detection_threads.split(",")] if a.detection_threads else [None]
    results = {}
    for spec in a.runs.split(","):
        cameras, width, height = (int(x) for x in spec.split("x"))
        for _ in range(a.repeat):
            for threads in settings:
                results.setdefault((spec, threads), []).append(run(a, cameras, width, height, threads))
    if a.repeat > 1 or len(settings) > 1:
        print("summary (median over the rounds; worst camera's skipped frames, cores, peak RSS, drops):")
        for (spec, threads), rs in results.items():
            med = lambda i: statistics.median(r[i] for r in rs)  # noqa: E731
            print(f"  {spec} detection_threads {'default' if threads is None else threads}: "
                  f"skipped {med(1):.1f} % (runs: {', '.join(f'{r[1]:.1f}' for r in rs)}), "
                  f"{med(2):.2f} cores, {med(3):.0f} MiB, {sum(r[0] for r in rs)} dropped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
