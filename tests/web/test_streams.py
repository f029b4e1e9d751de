#!/usr/bin/env python3
"""The web page's server under load and from another machine.

  streams: 20 clients streaming the live picture and one that stops reading do
           not change what the pipeline decides: the same deterministic replay
           gives the same frame counters, gate decisions and views as without
           them; the stopped reader is dropped after the send timeout.
  remote:  a client that is not on loopback is refused without the token and
           served with it (the URL `calibctl web` prints, its cookie, a Bearer
           header); the token file is private. Skipped without a non-loopback
           address.

    test_streams.py --calibd BIN --calibctl BIN --data DIR streams|remote
Exit 0 passed, 1 failed, 77 skipped.
"""
import argparse
import json
import os
import shutil
import socket
import stat
import subprocess
import sys
import tempfile
import threading
import time

from webtest import Calibd, free_port, http_get, interface_address, replay_dir, skip, wait_until

CLIENTS = 20


class Reader(threading.Thread):
    """Reads one live stream to the end, counting JPEG parts."""

    def __init__(self, host, port, path):
        super().__init__(daemon=True)
        self.sock = socket.create_connection((host, port), timeout=60)
        self.sock.sendall(f"GET {path} HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())
        self.parts = 0
        self.head = b""
        self.stop = False

    def run(self):
        tail = b""
        try:
            while not self.stop:
                chunk = self.sock.recv(65536)
                if not chunk:
                    break
                if len(self.head) < 200:
                    self.head += chunk[:200]
                data = tail + chunk
                self.parts += data.count(b"--calibdframe\r\n")
                tail = data[-16:]
        except OSError:
            pass


def stalled_client(host, port, path):
    """Asks for the stream and never reads (small receive buffer, so the server's
    sends soon block)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect((host, port))
    s.sendall(f"GET {path} HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())
    return s


def stalled_is_dropped(a, tmp, frames):
    """A browser that stops reading costs only its own connection: once the
    kernel's socket buffer is full, it is dropped after the send timeout, while
    a client that reads goes on. Returns the seconds until it was dropped."""
    work = os.path.join(tmp, "stalled")
    os.makedirs(work)
    http = f"127.0.0.1:{free_port()}"
    d = Calibd(a.calibd, work, f"replay:{frames}?fps=10&loop=1", http)
    host, port = http.split(":")
    reader = Reader(host, int(port), "/api/live?camera=camera")
    reader.start()
    stalled = stalled_client(host, int(port), "/api/live?camera=camera")
    try:
        t0 = time.monotonic()
        wait_until(lambda: d.control({"cmd": "status"})["daemon"]["http"]["streams_ended"] >= 1, 120, step=0.5,
                   what="the stalled stream to be dropped")
        seconds = time.monotonic() - t0
        h = d.control({"cmd": "status"})["daemon"]["http"]
        assert h["streams"] == 1 and reader.is_alive(), h
        parts = reader.parts
        wait_until(lambda: reader.parts > parts, 10, what="the reading client's next frame")
        return seconds
    finally:
        reader.stop = True
        reader.sock.close()
        stalled.close()
        assert d.stop() == 0


def outcome(cam):
    return {"frames": cam["frames"], "decisions": cam["decisions"], "views": cam["views"]}


def replay_once(a, tmp, name, frames, streams):
    """One run over the replay; the counters at its end (and the stream figures)."""
    work = os.path.join(tmp, name)
    os.makedirs(work)
    http = f"127.0.0.1:{free_port()}" if streams else None
    d = Calibd(a.calibd, work, f"replay:{frames}?fps=10&realtime=0", http, autostart=False)
    readers, stalled, figures = [], None, {}
    try:
        if streams:
            host, port = http.split(":")
            readers = [Reader(host, int(port), "/api/live?camera=camera") for _ in range(CLIENTS)]
            for r in readers:
                r.start()
            stalled = stalled_client(host, int(port), "/api/live?camera=camera")
            wait_until(lambda: d.control({"cmd": "status"})["daemon"]["http"]["streams"] == CLIENTS + 1, 20,
                       what=f"{CLIENTS + 1} open streams")
        t0 = time.monotonic()
        assert d.control({"cmd": "start", "camera": "camera"})["ok"]
        cam = wait_until(lambda: (lambda c: c if c["state"] == "finished" else None)(d.camera()), 240, step=0.1,
                         what="the replay to finish")
        figures["seconds"] = time.monotonic() - t0
        if streams:
            parts = sorted(r.parts for r in readers)
            figures["parts_min"], figures["parts_max"] = parts[0], parts[-1]
            assert parts[0] >= 2, f"a streaming client got only {parts[0]} frames: {parts}"
            assert all(r.is_alive() for r in readers), "a reading client lost its stream"
        return outcome(cam), figures
    finally:
        for r in readers:
            r.stop = True
            r.sock.close()
        if stalled:
            stalled.close()
        rc = d.stop()
        if rc != 0:
            print(d.tail())
        assert rc == 0, f"calibd exited with {rc}"


def case_streams(a, tmp):
    images = sorted(f for f in os.listdir(a.data) if f.endswith(".jpg"))
    frames = replay_dir(a.data, tmp, images, 8)
    baseline, f0 = replay_once(a, tmp, "baseline", frames, streams=False)
    loaded, f1 = replay_once(a, tmp, "streams", frames, streams=True)
    print("without streams:", json.dumps(baseline), f"{f0['seconds']:.1f} s")
    print(f"with {CLIENTS} streams + 1 stalled:", json.dumps(loaded), f"{f1['seconds']:.1f} s")
    print(f"frames per streaming client: {f1['parts_min']}..{f1['parts_max']}")
    assert baseline["frames"]["processed"] > 50, baseline
    assert loaded == baseline, "the streams changed what the pipeline decided"
    print(f"a client that stopped reading was dropped after {stalled_is_dropped(a, tmp, frames):.1f} s")


def case_remote(a, tmp):
    addr = interface_address()
    if not addr:
        skip("this machine has no non-loopback IPv4 address to bind the page to")
    try:
        port = free_port(addr)
    except OSError as e:
        skip(f"cannot bind {addr}: {e}")
    images = sorted(f for f in os.listdir(a.data) if f.endswith(".jpg"))[:3]
    frames = replay_dir(a.data, tmp, images, 2)
    d = Calibd(a.calibd, tmp, f"replay:{frames}?fps=5&loop=1", f"{addr}:{port}")
    try:
        base = f"http://{addr}:{port}"
        for path in ("/", "/api/status", "/api/live?camera=camera", "/app.js", "/api/status?token=0"):
            s, _, body = http_get(base + path)
            assert s == 401, f"{path} without the token: HTTP {s}"
        s, _, _ = http_get(base + "/api/command", method="POST", body=b'{"cmd":"reset"}',
                           headers={"Content-Type": "application/json"})
        assert s == 401, f"a command without the token: HTTP {s}"
        assert d.camera()["views"] >= 0 and d.control({"cmd": "status"})["daemon"]["http"]["refused"] >= 6

        p = subprocess.run([a.calibctl, "--socket", d.socket, "web"], capture_output=True, text=True, timeout=30)
        assert p.returncode == 0, p.stderr
        url = p.stdout.strip()
        assert url.startswith(base + "/?token="), url
        token = url.split("token=", 1)[1]
        mode = stat.S_IMODE(os.stat(os.path.join(d.state, "web.token")).st_mode)
        assert mode == 0o600, oct(mode)
        with open(os.path.join(d.state, "web.token")) as f:
            assert f.read().strip() == token

        s, headers, body = http_get(url)
        assert s == 200 and b"<title>calibd</title>" in body, s
        cookie = headers.get("Set-Cookie", "")
        assert cookie.startswith("calibd_token=" + token) and "HttpOnly" in cookie, cookie
        s, _, body = http_get(base + "/api/status", headers={"Cookie": cookie.split(";")[0]})
        assert s == 200 and json.loads(body)["ok"], s
        s, _, _ = http_get(base + "/api/status", headers={"Authorization": "Bearer " + token})
        assert s == 200, s
        wrong = token[:-1] + ("1" if token.endswith("0") else "0")  # one character off
        s, _, _ = http_get(base + "/api/status", headers={"Authorization": "Bearer " + wrong})
        assert s == 401, s
        s, _, body = http_get(base + "/api/command", method="POST", body=b'{"cmd":"capture"}',
                              headers={"Content-Type": "application/json", "Cookie": cookie.split(";")[0]})
        assert s == 200 and json.loads(body)["armed"], (s, body)
        print(f"remote client {addr}: refused without the token, served with it")
    finally:
        rc = d.stop()
        if rc != 0:
            print(d.tail())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--calibd", required=True)
    ap.add_argument("--calibctl", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("case", choices=["streams", "remote"])
    a = ap.parse_args()
    a.data = os.path.join(a.data, "opencv-left")
    tmp = tempfile.mkdtemp(prefix="calibd-web-")
    try:
        {"streams": case_streams, "remote": case_remote}[a.case](a, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
