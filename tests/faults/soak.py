#!/usr/bin/env python3
"""Soak: calibd with two looping replay cameras at 30 fps for a while, under a
status poller and a client that keeps connecting and disconnecting.

    soak.py --calibd BIN --data DIR [--seconds N] [--sample S] [--rss-margin-mib M]

Samples the daemon's RSS (/proc/PID/status VmRSS) and open fds (/proc/PID/fd)
every few seconds. At the end prints RSS/FD at start and end and the status
round-trip median and p99, and fails if the fds grew, the RSS grew by more than
the margin after warm-up, an error line is in the log, or the daemon died.
"""
import argparse
import json
import os
import random
import shutil
import socket
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from harness import Daemon, Failure, camera_yaml, data_copy, error_lines  # noqa: E402


def rss_kib(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise Failure("no VmRSS")


def fd_count(pid):
    return len(os.listdir(f"/proc/{pid}/fd"))


def percentile(values, q):
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, int(round(q * (len(v) - 1))))]


class Poller(threading.Thread):
    """`status` in a loop on one connection; records each round trip."""

    def __init__(self, path, stop, pause):
        super().__init__(daemon=True)
        self.path, self.stop, self.pause = path, stop, pause
        self.rtt_ms = []
        self.error = None
        self.idle = threading.Event()

    def run(self):
        s = None
        try:
            while not self.stop.is_set():
                if self.pause.is_set():
                    if s:
                        s.close()
                        s = None
                    self.idle.set()
                    time.sleep(0.05)
                    continue
                self.idle.clear()
                if s is None:
                    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
                    s.settimeout(30)
                    s.connect(self.path)
                    f = s.makefile("rb")
                t0 = time.perf_counter()
                s.sendall(b'{"v":1,"cmd":"status"}\n')
                rep = json.loads(f.readline())
                self.rtt_ms.append((time.perf_counter() - t0) * 1000.0)
                if not rep.get("ok") or len(rep.get("cameras", [])) != 2:
                    raise Failure(f"bad status reply: {rep}")
                time.sleep(0.02)
        except (OSError, ValueError, Failure) as e:
            self.error = f"status poller: {e!r}"
        finally:
            if s:
                s.close()
            self.idle.set()


class Churner(threading.Thread):
    """Connects and disconnects: a request and hang up, a watch dropped after one
    line, half a line, or nothing at all."""

    def __init__(self, path, stop, pause, rng):
        super().__init__(daemon=True)
        self.path, self.stop, self.pause, self.rng = path, stop, pause, rng
        self.connections = 0
        self.error = None
        self.idle = threading.Event()

    def run(self):
        try:
            while not self.stop.is_set():
                if self.pause.is_set():
                    self.idle.set()
                    time.sleep(0.05)
                    continue
                self.idle.clear()
                kind = self.rng.choice(("views", "watch", "half", "silent", "status"))
                with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                    s.settimeout(30)
                    s.connect(self.path)
                    if kind == "half":
                        s.sendall(b'{"v":1,"cmd":"sta')
                    elif kind != "silent":
                        s.sendall(json.dumps({"v": 1, "cmd": kind, "camera": "left"}).encode() + b"\n")
                        line = s.makefile("rb").readline()
                        if not json.loads(line).get("ok"):
                            raise Failure(f"{kind}: {line!r}")
                self.connections += 1
                time.sleep(self.rng.uniform(0.0, 0.05))
        except (OSError, ValueError, Failure) as e:
            self.error = f"connect/disconnect client: {e!r}"
        finally:
            self.idle.set()


def quiet_fds(d, clients, pause):
    """The fd count with no client connected and nothing in flight."""
    pause.set()
    for c in clients:
        c.idle.wait(10)
    time.sleep(1.0)  # the daemon notices the hang-ups
    # The least over a second: an image being read or a YAML being written
    # holds an fd for a moment.
    n = fd_count(d.proc.pid)
    for _ in range(10):
        time.sleep(0.1)
        n = min(n, fd_count(d.proc.pid))
    pause.clear()
    return n


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calibd", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--seconds", type=float, default=600)
    ap.add_argument("--sample", type=float, default=5.0, help="seconds between samples")
    ap.add_argument("--warmup", type=float, default=None, help="seconds before the RSS baseline (default 1/6)")
    ap.add_argument("--rss-margin-mib", type=float, default=16.0)
    ap.add_argument("--reset-every", type=float, default=15.0, help="reset the left camera this often (s), 0 = never")
    ap.add_argument("--keep", action="store_true", help="keep the work directory")
    args = ap.parse_args()
    warmup = args.warmup if args.warmup is not None else max(20.0, args.seconds / 6.0)

    work = tempfile.mkdtemp(prefix="calibd-soak-")
    # left accepts every detected frame (views, journal appends, solves all the
    # time; reset now and then so the solves stay bounded); right runs the
    # information gate, which on a paced replay mostly rejects (the board moves).
    cams = [camera_yaml(name, "replay:" + data_copy(args.data, os.path.join(work, name)) + "?fps=30&loop=1",
                        os.path.join(work, name + ".yaml"), gate=gate)
            for name, gate in (("left", "none"), ("right", "information"))]
    d = Daemon(args.calibd, work, cams, log_level="info")
    stop, pause = threading.Event(), threading.Event()
    rng = random.Random(1)
    samples = []  # (t, rss KiB, fds)
    failure = None
    resets = 0
    try:
        d.start()
        t_start = time.monotonic()
        pid = d.proc.pid
        fd_start = fd_count(pid)
        rss_start = rss_kib(pid)
        clients = [Poller(d.socket, stop, pause), Churner(d.socket, stop, pause, rng)]
        for c in clients:
            c.start()
        next_sample = t_start
        next_reset = t_start + args.reset_every if args.reset_every > 0 else float("inf")
        baseline = None
        while True:
            now = time.monotonic()
            if now - t_start >= args.seconds:
                break
            if not d.alive():
                raise Failure(f"calibd died (exit {d.proc.returncode})")
            for c in clients:
                if c.error:
                    raise Failure(c.error)
            if now >= next_reset:
                # The full cycle again: views accepted, solves, saves.
                rep = d.request("reset", camera="left")
                if not rep or not rep.get("ok"):
                    raise Failure(f"reset: {rep}")
                resets += 1
                next_reset += args.reset_every
            if now >= next_sample:
                samples.append((now - t_start, rss_kib(pid), fd_count(pid)))
                if baseline is None and now - t_start >= warmup:
                    # RSS follows the view count between resets: the warm-up's peak.
                    baseline = (max(s[1] for s in samples), quiet_fds(d, clients, pause))
                    print(f"baseline after {now - t_start:.0f} s warm-up: RSS {baseline[0]} KiB, fds {baseline[1]}",
                          flush=True)
                t, r, n = samples[-1]
                print(f"t={t:6.0f}s RSS {r} KiB fds {n}", flush=True)
                next_sample += args.sample
            time.sleep(0.2)
        if baseline is None:
            raise Failure("the run ended before the warm-up did")
        fd_end = quiet_fds(d, clients, pause)
        rss_end = rss_kib(pid)
        # The late peak against the warm-up's peak (one reset cycle apart at least).
        late = [s[1] for s in samples if s[0] >= args.seconds - max(warmup, args.reset_every * 1.5)]
        rss_late = max(late + [rss_end])
        stop.set()
        for c in clients:
            c.join(10)
            if c.error:
                raise Failure(c.error)
        status = d.request("status")
        cams = {c["name"]: c for c in status["cameras"]}
        rtt = clients[0].rtt_ms
        print(f"soak {args.seconds:.0f} s: RSS start {rss_start} KiB, after warm-up {baseline[0]} KiB, "
              f"end {rss_end} KiB (late peak {rss_late} KiB, overall peak {max(s[1] for s in samples)} KiB); "
              f"fds start {fd_start}, after warm-up {baseline[1]}, end {fd_end}")
        print(f"status round trips {len(rtt)}: median {percentile(rtt, 0.5):.2f} ms, "
              f"p99 {percentile(rtt, 0.99):.2f} ms, max {max(rtt):.2f} ms; "
              f"{clients[1].connections} connect/disconnect cycles, {resets} resets")
        for name, c in cams.items():
            print(f"  {name}: {c['state']}, {c['views']} views, frames {c['frames']}")
        if d.stop() != 0:
            raise Failure(f"calibd exited with {d.proc.returncode} on SIGTERM")
        if fd_end > baseline[1]:
            failure = f"open fds grew: {baseline[1]} after warm-up -> {fd_end} at the end"
        elif rss_late - baseline[0] > args.rss_margin_mib * 1024:
            failure = (f"RSS peak grew by {(rss_late - baseline[0]) / 1024:.1f} MiB after warm-up "
                       f"(margin {args.rss_margin_mib} MiB)")
        else:
            errors = error_lines(d.log_path)
            if errors:
                failure = f"{len(errors)} error lines in the log, first: {errors[0]}"
            for c in cams.values():
                if c["frames"]["processed"] < 10:
                    failure = f"camera {c['name']} processed only {c['frames']['processed']} frames"
    except Failure as e:
        failure = str(e)
    finally:
        stop.set()
        if d.alive():
            d.kill9()
    if failure:
        print(f"FAIL: {failure}\nwork directory kept: {work}\n--- log tail\n{d.tail(40)}", file=sys.stderr)
        return 1
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    print("soak: pass")
    return 0


if __name__ == "__main__":
    sys.exit(main())
