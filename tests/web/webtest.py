"""Helpers of the web page's tests: calibd with --http on a replay, HTTP
requests, and a DevTools-protocol client for headless Chromium (python3's
standard library only: no websocket module is assumed)."""
import base64
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from timescale import scaled  # noqa: E402
import calibd_process  # noqa: E402

SKIP = 77
PATTERN = "chessboard:9x6:0.025"


def skip(reason):
    print(f"SKIP: {reason}")
    sys.exit(SKIP)


wait_until = calibd_process.wait_until


def interface_address():
    """An IPv4 address of this machine that is not loopback, or None."""
    import fcntl
    for _, name in socket.if_nameindex():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                packed = fcntl.ioctl(s.fileno(), 0x8915, struct.pack("256s", name.encode()[:15]))  # SIOCGIFADDR
            except OSError:
                continue
        addr = socket.inet_ntoa(packed[20:24])
        if not addr.startswith("127."):
            return addr
    return None


def free_port(host="127.0.0.1"):
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def replay_dir(data, workdir, images, repeat, name="frames"):
    """A directory holding each of `images` `repeat` times in a row, so that a
    paced replay holds the board still for `repeat` frames at a time."""
    d = os.path.join(workdir, name)
    os.makedirs(d, exist_ok=True)
    n = 0
    for img in images:
        for _ in range(repeat):
            n += 1
            shutil.copyfile(os.path.join(data, img), os.path.join(d, f"f{n:04d}.jpg"))
    return d


class Calibd:
    """calibd on one replay camera (or the cameras of `config`) with the web page on `http`."""

    def __init__(self, calibd, workdir, source, http, extra=(), autostart=True, config=None):
        self.workdir = workdir
        self.socket = os.path.join(workdir, "control.sock")
        self.state = os.path.join(workdir, "state")
        self.log_path = os.path.join(workdir, "calibd.log")
        self.http = http
        env = dict(os.environ, LIBCAMERA_LOG_LEVELS="*:ERROR")
        for k in ("NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID", "LISTEN_FDS", "LISTEN_PID"):
            env.pop(k, None)
        if config is not None:  # cameras (and rigs) of a config file's text
            path = os.path.join(workdir, "calibd.yaml")
            with open(path, "w") as f:
                f.write(config)
            argv = [calibd, "--config", path]
        elif autostart:
            pattern = [] if "--pattern" in extra else ["--pattern", PATTERN]
            argv = [calibd, "--source", source, *pattern, "--output", "camera.yaml"]
        else:  # a camera that waits for `start` needs the config file
            config = os.path.join(workdir, "calibd.yaml")
            with open(config, "w") as f:
                f.write(f"cameras:\n  - name: camera\n    source: {json.dumps(source)}\n"
                        f"    pattern: {json.dumps(PATTERN)}\n    output: camera.yaml\n    autostart: false\n")
            argv = [calibd, "--config", config]
        argv += ["--socket", self.socket, "--state-dir", self.state, "--log-level", "info"]
        if http:
            argv += ["--http", http]
        self.log = open(self.log_path, "ab")
        self.proc = subprocess.Popen(argv + list(extra), stdout=self.log, stderr=subprocess.STDOUT, env=env)
        wait_until(self.ready, 30, what="calibd's control socket")

    def ready(self):
        return calibd_process.connectable(self.proc, self.socket, self.tail)

    def control(self, obj):
        return calibd_process.request(self.socket, dict(obj, v=1))

    def camera(self):
        return self.control({"cmd": "status"})["cameras"][0]

    def url(self, path=""):
        return f"http://{self.http}{path}"

    def tail(self, n=60):
        return calibd_process.log_tail(self.log_path, n)

    def stop(self):
        rc = calibd_process.terminate(self.proc, 15)
        self.log.close()
        return rc


def http_get(url, headers=None, method="GET", body=None, timeout=10):
    """(status, headers, body) of one request; 4xx/5xx are returned, not raised."""
    req = urllib.request.Request(url, data=body, headers=headers or {}, method=method)
    try:
        with urllib.request.urlopen(req, timeout=scaled(timeout)) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


class DevTools:
    """One page of a headless Chromium, driven over the DevTools protocol."""

    def __init__(self, workdir, width=1280, height=1400):
        exe = shutil.which("chromium") or shutil.which("chromium-browser")
        if not exe:
            skip("no chromium (scripts/setup.sh installs Debian's)")
        self.profile = tempfile.mkdtemp(prefix="chromium-", dir=workdir)
        argv = [exe, "--headless=new", "--disable-gpu", "--no-first-run", "--no-default-browser-check",
                "--disable-extensions", "--disable-background-networking", "--disable-dev-shm-usage",
                "--remote-debugging-port=0", f"--user-data-dir={self.profile}",
                f"--window-size={width},{height}", "about:blank"]
        if os.geteuid() == 0:
            argv.insert(1, "--no-sandbox")  # Chromium refuses to run as root with its sandbox
        self.log = open(os.path.join(workdir, "chromium.log"), "wb")
        self.proc = subprocess.Popen(argv, stdout=self.log, stderr=subprocess.STDOUT)
        port_file = os.path.join(self.profile, "DevToolsActivePort")
        try:
            wait_until(lambda: os.path.exists(port_file) or self.proc.poll() is not None, 60,
                       what="Chromium's DevTools port")
        except AssertionError:
            self.close()
            skip("headless Chromium did not start (no DevToolsActivePort within 60 s)")
        if self.proc.poll() is not None:
            skip(f"headless Chromium cannot run here (exit {self.proc.returncode}, see chromium.log)")
        time.sleep(0.2)
        with open(port_file) as f:
            port = int(f.readline())
        pages = wait_until(lambda: [t for t in self._targets(port) if t.get("type") == "page"], 30,
                           what="a page target")
        self._connect(pages[0]["webSocketDebuggerUrl"])
        self.next_id = 0

    @staticmethod
    def _targets(port):
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as r:
                return json.loads(r.read())
        except OSError:
            return []

    def _connect(self, ws_url):
        u = urllib.parse.urlparse(ws_url)
        self.sock = socket.create_connection((u.hostname, u.port), timeout=scaled(60))
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET {u.path} HTTP/1.1\r\nHost: {u.hostname}:{u.port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                           "Sec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise AssertionError("DevTools closed the connection during the handshake")
            head += chunk
        head, self.buf = head.split(b"\r\n\r\n", 1)
        if b" 101 " not in head.split(b"\r\n")[0]:
            raise AssertionError(f"DevTools refused the websocket: {head[:200]!r}")

    def _send(self, data):
        header = bytearray([0x81])  # FIN, text
        n = len(data)
        if n < 126:
            header.append(0x80 | n)
        elif n < 65536:
            header += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            header += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        self.sock.sendall(bytes(header) + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def _read(self, n):
        while len(self.buf) < n:
            chunk = self.sock.recv(1 << 20)
            if not chunk:
                raise EOFError("DevTools closed the connection")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def _receive(self):
        message = b""
        while True:
            b0, b1 = self._read(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._read(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._read(8))[0]
            payload = self._read(n)
            opcode = b0 & 0x0F
            if opcode == 8:
                raise EOFError("DevTools closed the websocket")
            if opcode in (9, 10):  # ping, pong
                continue
            message += payload
            if b0 & 0x80:
                return message

    def call(self, method, **params):
        self.next_id += 1
        mid = self.next_id
        self._send(json.dumps({"id": mid, "method": method, "params": params}).encode())
        while True:
            m = json.loads(self._receive())
            if m.get("id") == mid:
                if "error" in m:
                    raise AssertionError(f"{method}: {m['error']}")
                return m.get("result", {})

    def evaluate(self, expression):
        r = self.call("Runtime.evaluate", expression=expression, awaitPromise=True, returnByValue=True)
        if "exceptionDetails" in r:
            raise AssertionError(f"page script failed: {r['exceptionDetails']}")
        return r["result"].get("value")

    def navigate(self, url):
        self.call("Page.enable")
        self.call("Page.navigate", url=url)

    def screenshot(self, path):
        r = self.call("Page.captureScreenshot", format="png")
        with open(path, "wb") as f:
            f.write(base64.b64decode(r["data"]))
        return path

    def close(self):
        if getattr(self, "sock", None):
            self.sock.close()
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()
        shutil.rmtree(self.profile, ignore_errors=True)


def end_session(page, d, ok, shots, tmp):
    """Closes the page (a screenshot of it when the checks failed), stops calibd (its log's
    tail printed when they failed), keeps its log beside the screenshots and removes the
    work folder. Returns calibd's exit status."""
    if page:
        if not ok:
            try:
                page.screenshot(os.path.join(shots, "failed.png"))
            except Exception as e:  # the failure itself is what matters
                print(f"no screenshot of the failure: {e}")
        page.close()
    rc = d.stop()
    if not ok:
        print(d.tail())
    shutil.copy(d.log_path, os.path.join(shots, "calibd.log"))
    shutil.rmtree(tmp, ignore_errors=True)
    return rc
