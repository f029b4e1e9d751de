#!/usr/bin/env python3
"""Daemon figures: status round trip over the control socket while two replay
cameras run at 30 fps, and the daemon's RSS over a few minutes of replay.

    bench_daemon.py --calibd BIN --data DIR [--minutes 3] [--requests 2000]
"""
import argparse
import json
import os
import shutil
import signal
import socket
import statistics
import subprocess
import tempfile
import time


def rss_kib(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def percentile(xs, p):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(p / 100.0 * (len(xs) - 1))))]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--calibd", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--minutes", type=float, default=3.0)
    ap.add_argument("--requests", type=int, default=2000)
    a = ap.parse_args()

    tmp = tempfile.mkdtemp(prefix="calibd-bench-")
    try:
        cams = []
        for name in ("a", "b"):
            d = os.path.join(tmp, name)
            shutil.copytree(a.data, d, ignore=shutil.ignore_patterns("*.yml", "*.json", "*.md"))
            cams.append(f"  - name: {name}\n    source: \"replay:{d}?fps=30&loop=1\"\n"
                        f"    pattern: \"chessboard:9x6:0.025\"\n")
        sock = os.path.join(tmp, "control.sock")
        cfg = os.path.join(tmp, "calibd.yaml")
        with open(cfg, "w") as f:
            f.write(f"socket: {sock}\nstate_dir: {tmp}/state\nlog_level: warn\ncameras:\n" + "".join(cams))
        env = dict(os.environ, LIBCAMERA_LOG_LEVELS="*:ERROR")
        for k in ("NOTIFY_SOCKET", "WATCHDOG_USEC", "LISTEN_FDS", "LISTEN_PID"):
            env.pop(k, None)
        proc = subprocess.Popen([a.calibd, "--config", cfg], env=env)
        end = time.monotonic() + 30
        while not os.path.exists(sock) and time.monotonic() < end:
            time.sleep(0.05)
        time.sleep(3)  # let both pipelines reach steady state

        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.connect(sock)
        f = s.makefile("rwb")
        req = b'{"v":1,"cmd":"status"}\n'
        times = []
        frames = None
        for _ in range(a.requests):
            t0 = time.perf_counter()
            f.write(req)
            f.flush()
            rep = json.loads(f.readline())
            times.append((time.perf_counter() - t0) * 1000.0)
            frames = {c["name"]: c["frames"] for c in rep["cameras"]}
        s.close()
        fresh = []
        for _ in range(200):
            t0 = time.perf_counter()
            c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            c.connect(sock)
            c.sendall(req)
            data = b""
            while not data.endswith(b"\n"):
                data += c.recv(1 << 20)
            c.close()
            fresh.append((time.perf_counter() - t0) * 1000.0)
        print(f"status round trip, one connection, {a.requests} requests: median {statistics.median(times):.3f} ms,"
              f" p99 {percentile(times, 99):.3f} ms, max {max(times):.3f} ms")
        print(f"status round trip, new connection each: median {statistics.median(fresh):.3f} ms,"
              f" p99 {percentile(fresh, 99):.3f} ms")
        print(f"frames so far: {json.dumps(frames)}")

        start = time.monotonic()
        samples = []
        while time.monotonic() - start < a.minutes * 60:
            samples.append((time.monotonic() - start, rss_kib(proc.pid)))
            time.sleep(10)
        samples.append((time.monotonic() - start, rss_kib(proc.pid)))
        for t, r in samples[:: max(1, len(samples) // 10)] + [samples[-1]]:
            print(f"  t={t:6.0f} s  RSS {r / 1024:.1f} MiB")
        print(f"RSS after {a.minutes:.1f} min with two cameras at 30 fps: {samples[-1][1] / 1024:.1f} MiB "
              f"(first sample {samples[0][1] / 1024:.1f} MiB, max {max(r for _, r in samples) / 1024:.1f} MiB)")
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
