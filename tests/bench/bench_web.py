#!/usr/bin/env python3
"""The web page's cost: CPU calibd adds for one 1280x720 camera while the page's
live stream is open (5 fps, 640 px wide), and capture-to-browser latency on
loopback (the frame's capture time, as the source stamped it, to the moment the
whole JPEG has arrived here). Runs alternate without and with the stream, so a
busy machine affects both alike; medians are printed.

    bench_web.py --calibd BIN --data DIR [--seconds 15] [--runs 3] [--fps 30]
"""
import argparse
import os
import socket
import statistics
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "web"))
from webtest import Calibd, free_port, wait_until  # noqa: E402

PATTERN_720P = "charuco:4x5:0.054:0.0405:DICT_4X4_1000:inverted"
TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid, threads=None):
    """CPU time of the process, or of its threads whose name starts with one of `threads`."""
    paths = [f"/proc/{pid}/stat"]
    if threads:
        paths = []
        for tid in os.listdir(f"/proc/{pid}/task"):
            try:
                with open(f"/proc/{pid}/task/{tid}/comm") as f:
                    if f.read().strip().startswith(threads):
                        paths.append(f"/proc/{pid}/task/{tid}/stat")
            except OSError:
                pass
    total = 0
    for p in paths:
        try:
            with open(p) as f:
                fields = f.read().rsplit(")", 1)[1].split()
            total += int(fields[11]) + int(fields[12])  # utime + stime
        except OSError:
            pass
    return total / TICK


class Stream(threading.Thread):
    """Reads the page's live stream; records each frame's latency."""

    def __init__(self, host, port):
        super().__init__(daemon=True)
        self.sock = socket.create_connection((host, port), timeout=30)
        self.sock.sendall(f"GET /api/live?camera=camera HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())
        self.latencies_ms = []
        self.encode_ms = []  # capture to encoded, of the same frames
        self.parts = 0
        self.stop = False

    def run(self):
        buf = b""
        try:
            while not self.stop:
                chunk = self.sock.recv(1 << 16)
                if not chunk:
                    return
                buf += chunk
                while True:
                    start = buf.find(b"--calibdframe\r\n")
                    end = buf.find(b"\r\n\r\n", start)
                    if start < 0 or end < 0:
                        break
                    head = buf[start:end].decode(errors="replace").split("\r\n")
                    fields = dict(h.split(": ", 1) for h in head[1:] if ": " in h)
                    length = int(fields.get("Content-Length", "0"))
                    if len(buf) < end + 4 + length:
                        break
                    now = time.monotonic_ns()
                    captured = int(fields.get("X-Frame-Timestamp-Ns", "0"))
                    encoded = int(fields.get("X-Frame-Encoded-Ns", "0"))
                    # The first part is the frame encoded before we connected: not a latency.
                    if captured and self.parts > 0:
                        self.latencies_ms.append((now - captured) / 1e6)
                        self.encode_ms.append((encoded - captured) / 1e6)
                    self.parts += 1
                    buf = buf[end + 4 + length:]
        except OSError:
            pass


def measure(d, seconds, stream):
    host, port = d.http.split(":")
    s = Stream(host, int(port)) if stream else None
    if s:
        s.start()
        time.sleep(1.0)  # the encoder starts on demand
    web = ("calibd-live", "civetweb")
    c0, w0, t0 = cpu_seconds(d.proc.pid), cpu_seconds(d.proc.pid, web), time.monotonic()
    time.sleep(seconds)
    elapsed = time.monotonic() - t0
    cpu = (cpu_seconds(d.proc.pid) - c0) / elapsed * 100.0
    web_cpu = (cpu_seconds(d.proc.pid, web) - w0) / elapsed * 100.0
    lat, enc = [], []
    if s:
        s.stop = True
        s.sock.close()
        s.join(5)
        lat, enc = s.latencies_ms, s.encode_ms
    return cpu, lat, enc, web_cpu


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--calibd", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--fps", type=int, default=30)
    a = ap.parse_args()
    frames = os.path.join(a.data, "caliscope-charuco-720p")
    tmp = tempfile.mkdtemp(prefix="calibd-bench-web-")
    d = Calibd(a.calibd, tmp, f"replay:{frames}?fps={a.fps}&loop=1", f"127.0.0.1:{free_port()}",
               extra=["--pattern", PATTERN_720P])
    try:
        wait_until(lambda: d.camera()["frames"]["processed"] > 10, 60, what="frames")
        time.sleep(3)
        base, streamed, latencies, encoding, frames_seen, web_threads = [], [], [], [], [], []
        for _ in range(a.runs):
            base.append(measure(d, a.seconds, False)[0])
            cpu, lat, enc, web_cpu = measure(d, a.seconds, True)
            streamed.append(cpu)
            web_threads.append(web_cpu)
            latencies += lat
            encoding += enc
            frames_seen.append(len(lat) / a.seconds)
        detect_ms = d.camera()["timing_ms"]["detect_median"]
    finally:
        d.stop()
    b, s = statistics.median(base), statistics.median(streamed)
    print(f"1280x720 replay at {a.fps} fps, {a.runs} runs of {a.seconds:.0f} s each way")
    print(f"calibd CPU without the stream: median {b:.1f} % of a core (runs: "
          + ", ".join(f"{x:.1f}" for x in base) + ")")
    print(f"calibd CPU with the stream:    median {s:.1f} % of a core (runs: "
          + ", ".join(f"{x:.1f}" for x in streamed) + ")")
    print(f"added by the stream: {s - b:+.1f} % of a core (target <= 3 %); the web threads themselves "
          f"(encoder, civetweb): median {statistics.median(web_threads):.1f} % (runs: "
          + ", ".join(f"{x:.1f}" for x in web_threads) + ")")
    print(f"frames received: median {statistics.median(frames_seen):.1f} per second")
    if latencies:
        q = statistics.quantiles(latencies, n=20)
        print(f"capture-to-browser latency: median {statistics.median(latencies):.0f} ms, p95 {q[18]:.0f} ms, "
              f"max {max(latencies):.0f} ms over {len(latencies)} frames (target <= 200 ms)")
        print(f"  of which capture to encoded (detection, drawing, JPEG): median {statistics.median(encoding):.0f} ms")
    print(f"detection median {detect_ms:.0f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
