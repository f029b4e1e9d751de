"""Shared pieces of the fault-injection and soak scripts: a calibd process on a
config file, control-socket requests, a watch client, and a checker for the
OpenCV FileStorage intrinsics YAML. Standard library only."""
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import threading
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from timescale import scaled, time_scale  # noqa: E402,F401
import calibd_process  # noqa: E402
from calibd_process import request  # noqa: E402,F401

PATTERN = "chessboard:9x6:0.025"
SKIP = 77


class Failure(Exception):
    pass


def wait_until(pred, timeout, step=0.05, what="condition"):
    """pred()'s first true value; fails after timeout seconds scaled to the machine's speed."""
    return calibd_process.wait_until(pred, timeout, step, what, error=Failure)


def data_copy(src, dst):
    """A private copy of the images: a camera's identity (and state directory) is its directory."""
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("*.yml", "*.yaml", "*.json", "*.md"))
    return dst


def camera_yaml(name, source, output=None, gate="none", extra=None):
    cam = {"name": name, "source": source, "pattern": PATTERN, "gate": "{ mode: %s }" % gate,
           # A loaded machine: give the detector room (the default budget is 40 ms).
           "detector": "{ time_budget_ms: 5000 }"}
    if output:
        cam["output"] = output
    cam.update(extra or {})
    return "  - " + "\n    ".join(
        f"{k}: {v if v.startswith('{') else json.dumps(v)}" for k, v in cam.items()) + "\n"


class Daemon:
    """One calibd process started from a config file it writes itself."""

    def __init__(self, calibd, workdir, cameras, state_dir=None, log_level="info", max_clients=64):
        self.calibd = calibd
        self.workdir = workdir
        self.socket = os.path.join(workdir, "control.sock")
        self.state = state_dir or os.path.join(workdir, "state")
        self.config = os.path.join(workdir, "calibd.yaml")
        self.log_path = os.path.join(workdir, "calibd.log")
        os.makedirs(workdir, exist_ok=True)
        with open(self.config, "w") as f:
            f.write(f"socket: {self.socket}\nstate_dir: {self.state}\nlog_level: {log_level}\n"
                    f"idle_timeout_s: 600\nmax_clients: {max_clients}\ncameras:\n" + "".join(cameras))
        self.env = dict(os.environ)
        for k in ("NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID", "LISTEN_FDS", "LISTEN_PID"):
            self.env.pop(k, None)
        self.env["LIBCAMERA_LOG_LEVELS"] = "*:ERROR"
        self.proc = None
        self.log = None

    def start(self, timeout=60):
        self.log = open(self.log_path, "ab")
        self.log.write(b"=== start\n")
        self.log.flush()
        self.proc = subprocess.Popen([self.calibd, "--config", self.config], stdout=self.log,
                                     stderr=subprocess.STDOUT, env=self.env)
        wait_until(self.connectable, timeout, what="the control socket")
        return self

    def alive(self):
        return self.proc is not None and self.proc.poll() is None

    def connectable(self):
        return calibd_process.connectable(self.proc, self.socket, self.tail, error=Failure)

    def kill9(self):
        if self.alive():
            self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()
        self.log.close()

    def stop(self, timeout=20):
        rc = calibd_process.terminate(self.proc, timeout) if self.proc else None
        if self.log:
            self.log.close()
        return rc

    def tail(self, n=40):
        return calibd_process.log_tail(self.log_path, n)

    def request(self, cmd, timeout=30, **args):
        return request(self.socket, dict({"v": 1, "cmd": cmd}, **args), timeout)


class Watcher(threading.Thread):
    """A `watch` client recording the id of every view_accepted event until the daemon hangs up."""

    def __init__(self, path):
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.sock.connect(path)
        self.sock.sendall(b'{"v":1,"cmd":"watch"}\n')
        self.ids = []
        self.events = 0
        self.lock = threading.Lock()
        self.ready = threading.Event()

    def run(self):
        buf = b""
        try:
            while True:
                chunk = self.sock.recv(65536)
                if not chunk:
                    break
                buf += chunk
                while b"\n" in buf:
                    line, buf = buf.split(b"\n", 1)
                    msg = json.loads(line)
                    if msg.get("watching"):
                        self.ready.set()
                    if msg.get("event") == "view_accepted":
                        with self.lock:
                            self.ids.append(msg["id"])
                    self.events += 1
        except OSError:
            pass
        finally:
            self.ready.set()
            self.sock.close()

    def seen(self):
        with self.lock:
            return list(self.ids)


_MATRIX = re.compile(r"^(\w+): !!opencv-matrix\n   rows: (\d+)\n   cols: (\d+)\n   dt: d\n   data: \[([^\]]*)\]",
                     re.M)


def check_opencv_yaml(path):
    """Checks a complete OpenCV FileStorage intrinsics file; returns a description or raises Failure."""
    with open(path, "rb") as f:
        raw = f.read()
    try:
        text = raw.decode()
    except UnicodeDecodeError as e:
        raise Failure(f"{path}: not UTF-8: {e}")
    lines = text.split("\n")
    if lines[:2] != ["%YAML:1.0", "---"]:
        raise Failure(f"{path}: does not start with %YAML:1.0 / --- ({lines[:2]!r})")
    if not text.endswith("\n"):
        raise Failure(f"{path}: truncated (no final newline), {len(raw)} bytes")
    matrices = {}
    for m in _MATRIX.finditer(text):
        name, rows, cols, data = m.group(1), int(m.group(2)), int(m.group(3)), m.group(4)
        values = [float(x) for x in data.replace("\n", " ").split(",") if x.strip()]
        if len(values) != rows * cols:
            raise Failure(f"{path}: {name} has {len(values)} values for {rows}x{cols}")
        matrices[name] = values
    for need in ("camera_matrix", "distortion_coefficients"):
        if need not in matrices:
            raise Failure(f"{path}: no {need}")
    K = matrices["camera_matrix"]
    if len(K) != 9 or not (K[0] > 0 and K[4] > 0 and K[8] == 1.0):
        raise Failure(f"{path}: implausible camera_matrix {K}")
    scalars = dict(re.findall(r"^(image_width|image_height|avg_reprojection_error|solver_usable): (\S+)$", text, re.M))
    for need in ("image_width", "image_height", "avg_reprojection_error"):
        if need not in scalars:
            raise Failure(f"{path}: no {need}")
    # The last top-level block is the provenance map: its presence means the writer finished.
    if "\nprovenance:\n" not in text:
        raise Failure(f"{path}: no provenance block (incomplete file?)")
    return f"fx={K[0]:.2f} rms={scalars['avg_reprojection_error']}"


def error_lines(log_path):
    """Lines the daemon logged at error level or above."""
    out = []
    with open(log_path, "rb") as f:
        for line in f.read().decode(errors="replace").splitlines():
            # "2026-01-01 12:00:00.000 error message" (stderr sink pattern)
            if re.match(r"^\S+ \S+ (error|critical) ", line):
                out.append(line)
    return out
