"""What the Python tests share about a calibd process: waiting for a condition
on the machine's time scale, the control socket (is it up, one request per
connection), the log's tail and a stop by signal. Standard library only.

    sys.path.insert(0, <tests/>)
    from calibd_process import wait_until, connectable, request, log_tail, terminate
"""
import json
import signal
import socket
import subprocess
import time

from timescale import scaled, time_scale


def wait_until(pred, timeout, step=0.05, what="condition", error=AssertionError):
    """pred()'s first true value; raises `error` after timeout seconds scaled to the machine's speed."""
    timeout = scaled(timeout)
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        last = pred()
        if last:
            return last
        time.sleep(step)
    raise error(f"timed out after {timeout:.0f}s (time x{time_scale():.1f}) waiting for {what} (last: {last!r})")


def connectable(proc, path, tail, error=AssertionError):
    """Whether the control socket at `path` accepts; raises `error` (with tail()) if calibd has exited."""
    if proc.poll() is not None:
        raise error(f"calibd exited with {proc.returncode}:\n{tail()}")
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        try:
            s.connect(path)
            return True
        except OSError:
            return False


def request(path, obj_or_line, timeout=30):
    """One request (a JSON object, or a raw line) on a fresh connection; the parsed
    reply, None if the peer hung up without one."""
    line = obj_or_line if isinstance(obj_or_line, (bytes, str)) else json.dumps(obj_or_line)
    if isinstance(line, str):
        line = line.encode()
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(scaled(timeout))
        s.connect(path)
        s.sendall(line + b"\n")
        data = b""
        while not data.endswith(b"\n"):
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
    return json.loads(data) if data.strip() else None


def log_tail(path, n):
    """The last n lines of the log at `path` ("" when there is none)."""
    try:
        with open(path, "rb") as f:
            return b"\n".join(f.read().splitlines()[-n:]).decode(errors="replace")
    except OSError:
        return ""


def terminate(proc, timeout, sig=signal.SIGTERM):
    """Sends `sig` to a running calibd and waits (scaled); kills it after the timeout."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(scaled(timeout))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode
