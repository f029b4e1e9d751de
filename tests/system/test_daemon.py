#!/usr/bin/env python3
"""System tests: calibd started for real on replay sources, driven through calibctl
and raw sockets. Usage:
    test_daemon.py --calibd BIN --calibctl BIN --data DIR [unittest names...]
"""
import argparse
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
import unittest
import zlib

import yaml  # python3-yaml (scripts/setup.sh)

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from timescale import scaled, time_scale  # noqa: E402,F401
import calibd_process  # noqa: E402

ARGS = None
PATTERN = "chessboard:9x6:0.025"


wait_until = calibd_process.wait_until


class Daemon:
    """One calibd process with its own socket and state directory."""

    def __init__(self, workdir, config=None, cli=None, env=None, name="calibd"):
        self.workdir = workdir
        self.socket = os.path.join(workdir, "control.sock")
        self.state = os.path.join(workdir, "state")
        os.makedirs(self.state, exist_ok=True)
        self.config_path = os.path.join(workdir, "calibd.yaml")
        self.log_path = os.path.join(workdir, name + ".log")
        self.env = dict(os.environ)
        for k in ("NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID", "LISTEN_FDS", "LISTEN_PID",
                  "JOURNAL_STREAM", "INVOCATION_ID"):
            self.env.pop(k, None)
        self.env["LIBCAMERA_LOG_LEVELS"] = "*:ERROR"
        self.env.update(env or {})
        self.proc = None
        if config is not None:
            self.write_config(config)
            self.argv = [ARGS.calibd, "--config", self.config_path, "--log-level", "debug"]
        else:
            self.argv = [ARGS.calibd] + cli + ["--socket", self.socket, "--state-dir", self.state,
                                              "--log-level", "debug"]

    def write_config(self, cameras, extra=""):
        text = textwrap.dedent(f"""\
            socket: {self.socket}
            state_dir: {self.state}
            log_level: debug
            idle_timeout_s: 5
            max_clients: 32
            {extra}
            cameras:
            """)
        for cam in cameras:
            cam = dict(cam)
            # Loaded machines: give the detector room (the default budget is 40 ms).
            cam.setdefault("detector", "{ time_budget_ms: 5000 }")
            text += "  - " + "\n    ".join(
                f"{k}: {v if not isinstance(v, str) or v.startswith('{') else json.dumps(v)}"
                for k, v in cam.items()) + "\n"
        with open(self.config_path, "w") as f:
            f.write(text)

    def start(self, wait=True, **popen):
        self.log = open(self.log_path, "ab")
        self.proc = subprocess.Popen(self.argv, stdout=self.log, stderr=subprocess.STDOUT, env=self.env, **popen)
        if wait:
            wait_until(self.connectable, 30, what="the control socket")
        return self

    def connectable(self):
        return calibd_process.connectable(self.proc, self.socket, self.tail)

    # What a sanitizer build writes when it finds a race, a leak or undefined
    # behaviour (a TSan report alone does not stop the daemon).
    SANITIZER_MARKERS = (b"WARNING: ThreadSanitizer:", b"ERROR: AddressSanitizer:", b"ERROR: LeakSanitizer:",
                         b": runtime error: ")

    def sanitizer_report(self, lines=60):
        """The first sanitizer report in the log (its first `lines` lines), or None."""
        try:
            with open(self.log_path, "rb") as f:
                log = f.read().splitlines()
        except OSError:
            return None
        for i, line in enumerate(log):
            if any(m in line for m in self.SANITIZER_MARKERS):
                return b"\n".join(log[i:i + lines]).decode(errors="replace")
        return None

    def tail(self, n=40):
        return calibd_process.log_tail(self.log_path, n)

    def stop(self, sig=signal.SIGTERM, timeout=10):
        if not self.proc:
            return None
        rc = calibd_process.terminate(self.proc, timeout, sig)
        self.log.close()
        return rc

    def ctl(self, *args, check=True, timeout=60):
        """Runs calibctl --json; returns (rc, list of parsed lines, stderr)."""
        p = subprocess.run([ARGS.calibctl, "--socket", self.socket, "--json", *args],
                           capture_output=True, text=True, timeout=scaled(timeout))
        lines = [json.loads(l) for l in p.stdout.splitlines() if l.strip()]
        if check and p.returncode != 0:
            raise AssertionError(f"calibctl {' '.join(args)} -> {p.returncode}: {p.stderr}\n{self.tail()}")
        return p.returncode, lines, p.stderr

    def status(self, camera=None):
        args = ["status"] + (["--camera", camera] if camera else [])
        rc, lines, _ = self.ctl(*args)
        return lines[0]

    def camera(self, name=None):
        cams = self.status()["cameras"]
        if name is None:
            return cams[0]
        return next(c for c in cams if c["name"] == name)


def raw_request(path, obj_or_line, timeout=5):
    return calibd_process.request(path, obj_or_line, timeout)


class Base(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="calibd-sys-")
        self.daemons = []

    def tearDown(self):
        for d in self.daemons:
            d.stop(signal.SIGKILL)
        # A report fails the test even when the daemon was killed before it could exit with one.
        reports = [(d.log_path, r) for d in self.daemons for r in [d.sanitizer_report()] if r]
        if self._outcome_ok() and not reports:
            shutil.rmtree(self.tmp, ignore_errors=True)
        else:
            for d in self.daemons:
                sys.stderr.write(f"--- {d.log_path}\n{d.tail(80)}\n")
        for path, report in reports:
            sys.stderr.write(f"--- sanitizer report in {path}\n{report}\n")
        if reports:
            self.fail("sanitizer report in the daemon's log: " +
                      "; ".join(f"{path}: {report.splitlines()[0]}" for path, report in reports))

    def _outcome_ok(self):
        res = getattr(self, "_outcome", None)
        if res is None:
            return True
        errors = getattr(res, "errors", None)
        if errors is None and hasattr(res, "result"):
            errors = res.result.errors + res.result.failures
        return not any(e for _, e in (errors or []) if e)

    def data_copy(self, name):
        """A private copy of the images (each camera's identity is its directory)."""
        dst = os.path.join(self.tmp, name)
        shutil.copytree(ARGS.data, dst, ignore=shutil.ignore_patterns("*.yml", "*.json", "*.md"))
        return dst

    def daemon(self, cameras=None, cli=None, env=None, workdir=None, start=True, extra=""):
        d = Daemon(workdir or self.tmp, config=cameras, cli=cli, env=env)
        if cameras is not None and extra:
            d.write_config(cameras, extra)
        self.daemons.append(d)
        if start:
            d.start()
        return d

    def wait_finished(self, d, camera=None, timeout=120):
        def done():
            c = d.camera(camera)
            return c if c["state"] in ("finished", "done") and c.get("calibration") else None
        return wait_until(done, timeout, step=0.2, what="the replay to finish with a calibration")


class TestAllCommands(Base):
    def test_every_command(self):
        src = self.data_copy("left")
        out = os.path.join(self.tmp, "left.yaml")
        chain = os.path.join(self.tmp, "left.camchain.yaml")
        d = self.daemon([{"name": "left", "source": "replay:" + src, "pattern": PATTERN, "output": out,
                          "kalibr": chain, "gate": "{ mode: none }"}])
        st = d.status()
        self.assertEqual(st["v"], 1)
        self.assertTrue(st["ok"])
        cam = st["cameras"][0]
        for key in ("name", "state", "views", "frames", "calibration"):
            self.assertIn(key, cam)
        self.assertEqual(cam["name"], "left")

        cam = self.wait_finished(d)
        self.assertGreaterEqual(cam["views"], 10)
        calib = cam["calibration"]
        self.assertLess(calib["rms"], 1.0)

        # views: ids, frames, reasons
        _, [views], _ = d.ctl("views")
        ids = [v["id"] for v in views["views"]]
        self.assertEqual(len(ids), cam["views"])
        self.assertEqual(ids, sorted(ids))
        self.assertTrue(all(v["frame"].endswith(".jpg") for v in views["views"]))

        # calibrate: the reply carries a calibration
        _, [rep], _ = d.ctl("calibrate")
        self.assertTrue(rep["ok"])
        K = rep["calibration"]["camera_matrix"]
        self.assertGreater(K[0][0], 100)
        self.assertTrue(0 < K[0][2] < 640 and 0 < K[1][2] < 480)

        # save: configured output, then an explicit path
        _, [rep], _ = d.ctl("save")
        self.assertEqual(rep["written"], out)
        with open(out) as f:
            text = f.read()
        self.assertIn("camera_matrix", text)
        # ... and Kalibr's camchain beside it (kalibr:), the same camera
        with open(chain) as f:
            cam0 = yaml.safe_load(f)["cam0"]
        self.assertEqual(cam0["camera_model"], "pinhole")
        self.assertEqual(cam0["distortion_model"], "radtan")
        self.assertEqual(len(cam0["distortion_coeffs"]), 4)
        self.assertEqual(cam0["resolution"], [640, 480])
        self.assertEqual(cam0["rostopic"], "/left/image_raw")
        self.assertAlmostEqual(cam0["intrinsics"][0], K[0][0], delta=1.0)
        self.assertAlmostEqual(cam0["intrinsics"][2], K[0][2], delta=1.0)

        # check: the saved calibration against the kept views holds (exit 0);
        # the camchain with a focal length 2 % longer has moved (exit 4);
        # a file that is no calibration is refused (exit 1)
        _, [rep], _ = d.ctl("check")
        self.assertEqual(rep["verdict"], "holds", rep["reason"])
        self.assertEqual(rep["check"], out)
        self.assertEqual(len(rep["views"]), cam["views"])
        moved = dict(cam0)
        moved["intrinsics"] = [cam0["intrinsics"][0] * 1.02, cam0["intrinsics"][1] * 1.02] + cam0["intrinsics"][2:]
        knocked = os.path.join(self.tmp, "knocked.camchain.yaml")
        with open(knocked, "w") as f:
            yaml.safe_dump({"cam0": moved}, f)
        rc, [rep], _ = d.ctl("check", knocked, check=False)
        self.assertEqual(rc, 4, rep)
        self.assertEqual(rep["verdict"], "moved")
        self.assertFalse(rep["predicted_sigma"]["saved_covariance"])
        rc, [rep], _ = d.ctl("check", os.path.join(self.tmp, "nothing.yaml"), check=False)
        self.assertEqual(rc, 1)
        self.assertIn("nothing.yaml", rep["error"]["message"])
        other = os.path.join(self.tmp, "other.yaml")
        _, [rep], _ = d.ctl("save", other)
        self.assertTrue(os.path.getsize(other) > 100)

        # snapshot: calibctl writes the PNG; and the daemon writes it
        png = os.path.join(self.tmp, "snap.png")
        _, [rep], _ = d.ctl("snapshot", png)
        with open(png, "rb") as f:
            self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")
        png2 = os.path.join(self.tmp, "snap2.png")
        d.ctl("snapshot", "--daemon-writes", png2)
        self.assertEqual(os.path.getsize(png2), rep["bytes"])

        # discard a view; discarding it again fails with bad_request
        victim = ids[0]
        _, [rep], _ = d.ctl("discard", str(victim))
        self.assertEqual(rep["discarded"], victim)
        self.assertEqual(d.camera()["views"], len(ids) - 1)
        rc, [rep], _ = d.ctl("discard", str(victim), check=False)
        self.assertEqual(rc, 1)
        self.assertEqual(rep["error"]["code"], "bad_request")

        # capture / stop / start
        _, [rep], _ = d.ctl("capture")
        self.assertTrue(rep["ok"])
        _, [rep], _ = d.ctl("stop")
        self.assertTrue(rep["ok"])
        _, [rep], _ = d.ctl("start")
        self.assertTrue(rep["ok"])

        # watch: the stream starts with the reply, then events (counters at least once a second)
        rc, lines, _ = d.ctl("watch", "--seconds", "3")
        self.assertEqual(rc, 0)
        self.assertTrue(lines[0]["watching"])
        self.assertTrue(all(l["v"] == 1 for l in lines))

        # reset: no views left
        _, [rep], _ = d.ctl("reset")
        wait_until(lambda: d.camera()["views"] == 0 or d.camera()["state"] == "capturing", 10)
        _, [views], _ = d.ctl("views")
        self.assertLessEqual(len(views["views"]), 13)

        # unknown camera, bad calls, no daemon
        rc, [rep], _ = d.ctl("--camera", "nope", "status", check=False)
        self.assertEqual(rc, 1)
        self.assertEqual(rep["error"]["code"], "unknown_camera")
        rc, _, err = d.ctl("save", "relative/../x.yaml", check=False)  # calibctl makes it absolute
        self.assertIn(rc, (0, 1))
        p = subprocess.run([ARGS.calibctl, "--socket", os.path.join(self.tmp, "none.sock"), "status"],
                           capture_output=True, text=True)
        self.assertEqual(p.returncode, 3)
        self.assertIn("cannot connect", p.stderr)

        # human output renders the status
        p = subprocess.run([ARGS.calibctl, "--socket", d.socket, "status"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("left", p.stdout)
        self.assertIn("views", p.stdout)
        p = subprocess.run([ARGS.calibctl, "--socket", d.socket, "views"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr)

        # raw protocol: id echoed, version checked
        rep = raw_request(d.socket, {"v": 1, "cmd": "status", "id": "abc"})
        self.assertEqual(rep["id"], "abc")
        rep = raw_request(d.socket, {"cmd": "status"})
        self.assertEqual(rep["error"]["code"], "bad_version")
        # a wrongly typed argument is the client's mistake, not an internal error
        rep = raw_request(d.socket, {"v": 1, "cmd": "views", "corners": 1})
        self.assertEqual(rep["error"]["code"], "bad_request")
        self.assertEqual(d.stop(), 0)


class TestKillAndRestart(Base):
    def cameras(self, src):
        return [{"name": "left", "source": "replay:" + src, "pattern": PATTERN, "output": "left.yaml",
                 "gate": "{ mode: none }"}]

    @staticmethod
    def blank_out(src):
        """Leaves the camera (same directory, so the same identity) with one board-less
        frame, so that after the restart only the journal can bring views back."""
        for f in os.listdir(src):
            os.unlink(os.path.join(src, f))
        with open(os.path.join(src, "blank.pgm"), "wb") as f:
            f.write(b"P5\n640 480\n255\n" + bytes([128]) * (640 * 480))

    def test_finished_session_survives_kill9(self):
        src = self.data_copy("left")
        d = self.daemon(self.cameras(src))
        before = self.wait_finished(d)
        _, [v1], _ = d.ctl("views", "--corners")
        _, [c1], _ = d.ctl("calibrate")
        d.stop(signal.SIGKILL)

        self.blank_out(src)
        d2 = self.daemon(self.cameras(src))
        wait_until(lambda: d2.camera()["views"] == before["views"], 30, what="the views to be restored")
        _, [v2], _ = d2.ctl("views", "--corners")
        strip = lambda vs: [(v["id"], v["frame"], v["points"]) for v in vs["views"]]
        self.assertEqual(strip(v1), strip(v2))  # corners bit-exact through the journal
        _, [c2], _ = d2.ctl("calibrate")
        k1, k2 = c1["calibration"]["camera_matrix"], c2["calibration"]["camera_matrix"]
        for r in range(3):
            for c in range(3):
                self.assertAlmostEqual(k1[r][c], k2[r][c], delta=1e-6 * max(1.0, abs(k1[r][c])))
        for a, b in zip(c1["calibration"]["distortion"], c2["calibration"]["distortion"]):
            self.assertAlmostEqual(a, b, delta=1e-6)
        self.assertAlmostEqual(c1["calibration"]["rms"], c2["calibration"]["rms"], delta=1e-9)

    def test_kill9_mid_session_keeps_every_reported_view(self):
        src = self.data_copy("left")
        d = self.daemon(self.cameras(src + "?fps=4"))
        seen = []
        watcher = subprocess.Popen([ARGS.calibctl, "--socket", d.socket, "--json", "watch"],
                                   stdout=subprocess.PIPE, text=True)

        def read():
            for line in watcher.stdout:
                e = json.loads(line)
                if e.get("event") == "view_accepted":
                    seen.append(e["id"])
        t = threading.Thread(target=read, daemon=True)
        t.start()
        wait_until(lambda: len(seen) >= 3, 60, what="three accepted views")
        d.stop(signal.SIGKILL)
        t.join(5)
        watcher.kill()
        watcher.wait()

        self.blank_out(src)
        d2 = self.daemon(self.cameras(src + "?fps=4"))
        def restored():
            _, [v], _ = d2.ctl("views")
            return [x["id"] for x in v["views"]] or None
        ids = wait_until(restored, 30, what="restored views")
        # Every view reported to the operator was journaled first; at most one more
        # (journaled, then killed before its event went out) may be there. The
        # watcher may have connected after the first views were accepted, so the
        # reported ones are compared from the first one it saw.
        self.assertIn(seen[0], ids)
        first = ids.index(seen[0])
        self.assertEqual(ids[first:first + len(seen)], seen)
        self.assertLessEqual(len(ids) - first - len(seen), 1)


class TestBadClients(Base):
    def test_misbehaving_clients_do_not_stall_the_daemon(self):
        src = self.data_copy("left")
        d = self.daemon([{"name": "c", "source": "replay:" + src + "?fps=30&loop=1", "pattern": PATTERN}])
        path = d.socket

        # garbage and invalid JSON: error replies, the connection stays usable
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.settimeout(scaled(5))
        s.connect(path)
        f = s.makefile("rwb")
        for line, code in ((b"\x00\xff garbage", "bad_json"), (b"{\"v\":1,", "bad_json"),
                           (b"[1,2,3]", "bad_json"), (b"{\"v\":1,\"cmd\":\"fly\"}", "unknown_command"),
                           (b"{\"v\":1,\"cmd\":\"discard\",\"view\":\"x\"}", "bad_request")):
            f.write(line + b"\n")
            f.flush()
            rep = json.loads(f.readline())
            self.assertEqual(rep["error"]["code"], code, line)
        f.write(b"{\"v\":1,\"cmd\":\"status\"}\n")
        f.flush()
        self.assertTrue(json.loads(f.readline())["ok"])
        s.close()

        # an over-long line: error reply, then the daemon hangs up
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.settimeout(scaled(5))
        s.connect(path)
        try:
            s.sendall(b"{\"v\":1,\"cmd\":\"status\",\"pad\":\"" + b"x" * (80 * 1024))
        except (BrokenPipeError, ConnectionResetError):
            pass
        data = b""
        try:
            while True:
                chunk = s.recv(4096)
                if not chunk:
                    break
                data += chunk
        except (ConnectionResetError, socket.timeout):
            pass
        s.close()
        self.assertEqual(json.loads(data.splitlines()[0])["error"]["code"], "line_too_long")

        # half a line then hang-up, many times
        for _ in range(50):
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.connect(path)
            s.sendall(b"{\"v\":1,\"cmd\":\"sta")
            s.close()

        # a flood of connections: beyond max_clients they are refused with a reason
        held, refused = [], 0
        for _ in range(60):
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            for attempt in range(100):
                try:
                    s.connect(path)
                    break
                except BlockingIOError:  # backlog full for a moment on a loaded machine
                    time.sleep(0.01)
            held.append(s)
        # Read the refusals as they come, until enough have (or the scaled limit passes).
        pending = list(held)
        def enough_refused():
            nonlocal refused
            for s in list(pending):
                try:
                    s.setblocking(False)
                    data = s.recv(4096)
                except BlockingIOError:
                    continue
                except ConnectionResetError:
                    data = b""
                pending.remove(s)
                if b"too_many_clients" in data:
                    refused += 1
            return refused >= 60 - 32 - 1
        try:
            wait_until(enough_refused, 5, step=0.02, what="the clients beyond max_clients to be refused")
        except AssertionError:
            pass  # the count below says how many were
        self.assertGreaterEqual(refused, 60 - 32 - 1)
        # ...while others are still served promptly
        for s in held:
            s.close()
        t0 = time.monotonic()
        def served():
            r = raw_request(path, {"v": 1, "cmd": "status"})
            return r if r and r.get("ok") else None
        rep = wait_until(served, 5, what="a status reply once the flood is gone")
        self.assertTrue(rep["ok"])
        print(f"served {time.monotonic() - t0:.3f} s after the flood (time x{time_scale():.1f})")

        # a silent client is closed after idle_timeout_s (5 s in these configs)
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.connect(path)
        s.settimeout(scaled(15))
        t0 = time.monotonic()
        self.assertEqual(s.recv(1), b"")
        self.assertGreater(time.monotonic() - t0, 3)  # a lower bound: a slow machine only lengthens it
        s.close()
        self.assertEqual(d.stop(), 0)


class TestUnauthorized(Base):
    def run_as_nobody(self, path, groups):
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:
            try:
                os.close(r)
                os.setgroups(groups)
                os.setgid(65534)
                os.setuid(65534)
                reply = calibd_process.request(path, {"v": 1, "cmd": "status"}, 5)
                os.write(w, json.dumps(reply).encode() if reply is not None else b"EOF")
                os._exit(0)
            except BaseException as e:  # noqa
                os.write(w, ("ERR " + repr(e)).encode())
                os._exit(1)
        os.close(w)
        out = b""
        while True:
            chunk = os.read(r, 1 << 20)
            if not chunk:
                break
            out += chunk
        os.close(r)
        os.waitpid(pid, 0)
        return out

    def test_other_uid_is_refused_group_member_is_allowed(self):
        if os.geteuid() != 0:
            self.skipTest("needs root to run a client as nobody")
        src = self.data_copy("left")
        # Group 'video' stands for the configured socket group.
        import grp
        gid = grp.getgrnam("video").gr_gid
        os.chmod(self.tmp, 0o755)
        d = self.daemon(cli=["--source", "replay:" + src, "--pattern", PATTERN, "--socket-group", "video"])
        os.chmod(d.socket, 0o666)  # let nobody reach the socket: the daemon's own check is tested
        out = self.run_as_nobody(d.socket, [])
        rep = json.loads(out)
        self.assertFalse(rep["ok"])
        self.assertEqual(rep["error"]["code"], "unauthorized")
        out = self.run_as_nobody(d.socket, [gid])
        rep = json.loads(out)
        self.assertTrue(rep["ok"], out)
        # ...and root still gets served
        self.assertTrue(d.status()["ok"])


class TestTwoCameras(Base):
    def test_failing_camera_does_not_stop_the_other(self):
        src = self.data_copy("left")
        cams = [{"name": "good", "source": "replay:" + src, "pattern": PATTERN, "output": "good.yaml",
                 "gate": "{ mode: none }"},
                {"name": "bad", "source": "replay:" + os.path.join(self.tmp, "missing"), "pattern": PATTERN,
                 "output": "bad.yaml"}]
        d = self.daemon(cams)
        good = self.wait_finished(d, "good")
        self.assertGreaterEqual(good["views"], 10)
        bad = d.camera("bad")
        self.assertEqual(bad["state"], "failed")
        self.assertIsNone(bad["calibration"])
        # commands need a camera name when there are two
        rc, [rep], _ = d.ctl("views", check=False)
        self.assertEqual(rc, 1)
        self.assertEqual(rep["error"]["code"], "bad_request")
        rc, [rep], _ = d.ctl("--camera", "good", "save", check=False)
        self.assertEqual(rc, 0)
        self.assertTrue(os.path.exists(os.path.join(d.state, "good.yaml")))
        rc, [rep], _ = d.ctl("--camera", "bad", "save", check=False)
        self.assertEqual(rc, 1)
        self.assertEqual(rep["error"]["code"], "not_ready")
        self.assertEqual(d.stop(), 0)

    def test_two_paced_cameras_run_at_once(self):
        a, b = self.data_copy("a"), self.data_copy("b")
        cams = [{"name": "a", "source": "replay:" + a + "?fps=30&loop=1", "pattern": PATTERN},
                {"name": "b", "source": "replay:" + b + "?fps=30&loop=1", "pattern": PATTERN}]
        d = self.daemon(cams)
        t0 = time.monotonic()
        def both_running():
            frames = {c["name"]: c["frames"].get("delivered", 0) for c in d.status()["cameras"]}
            return frames if frames["a"] > 30 and frames["b"] > 30 else None
        frames = wait_until(both_running, 10, step=0.2, what="30 frames on each camera")
        print(f"both cameras past 30 frames after {time.monotonic() - t0:.1f} s: {frames}")
        # By default the cameras share one pool of detection threads, one a core.
        pool = d.status()["daemon"]["detection"]
        self.assertEqual(pool["threads"], os.cpu_count(), pool)
        self.assertEqual(pool["cameras"], 2, pool)
        self.assertEqual(pool["dedicated"], 0, pool)
        self.assertGreater(pool["steps"], 0, pool)
        self.assertEqual(d.stop(), 0)

    def test_a_stills_camera_has_a_detection_thread_of_its_own(self):
        # One shared thread: the paced camera is looked at while the stills are
        # searched (seconds each), on the stills camera's own thread.
        a, b = self.data_copy("a"), self.data_copy("b")
        cams = [{"name": "stills", "source": "replay:" + a, "pattern": PATTERN},
                {"name": "video", "source": "replay:" + b + "?fps=30&loop=1", "pattern": PATTERN}]
        d = self.daemon(cams, extra="detection_threads: 1")
        pool = wait_until(lambda: (lambda p: p if p["dedicated"] == 1 else None)(d.status()["daemon"]["detection"]),
                          10, step=0.2, what="the stills camera on a thread of its own")
        self.assertEqual((pool["threads"], pool["cameras"]), (1, 2), pool)
        before = d.camera("video")["frames"].get("processed", 0)
        self.wait_finished(d, "stills")
        self.assertGreater(d.camera("video")["frames"].get("processed", 0), before + 10)
        text = subprocess.run([ARGS.calibctl, "--socket", d.socket, "status"], capture_output=True, text=True).stdout
        self.assertIn("detection: 1 thread(s) shared by 2 camera(s) (1 on a thread of its own)", text)
        self.assertEqual(d.stop(), 0)

    def test_a_thread_per_camera(self):
        a = self.data_copy("a")
        d = self.daemon([{"name": "a", "source": "replay:" + a + "?fps=30&loop=1", "pattern": PATTERN}],
                        extra="detection_threads: 0")
        wait_until(lambda: d.camera("a")["frames"].get("processed", 0) > 10, 30, what="frames looked at")
        self.assertEqual(d.status()["daemon"]["detection"]["threads"], 0)
        self.assertEqual(d.status()["daemon"]["detection"]["cameras"], 1)
        self.assertEqual(d.stop(), 0)


class NotifyListener:
    def __init__(self, path):
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(path)
        self.sock.settimeout(0.2)
        self.messages = []

    def drain_until(self, pred, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                self.messages.append(self.sock.recv(4096).decode())
            except socket.timeout:
                pass
            if pred(self.messages):
                return True
        return False

    def count(self, key):
        return sum(1 for m in self.messages for l in m.splitlines() if l == key)


class TestNotify(Base):
    def test_ready_watchdog_stopping(self):
        src = self.data_copy("left")
        n = NotifyListener(os.path.join(self.tmp, "notify.sock"))
        d = self.daemon(cli=["--source", "replay:" + src + "?fps=30&loop=1", "--pattern", PATTERN],
                        env={"NOTIFY_SOCKET": n.path, "WATCHDOG_USEC": "1000000"})
        self.assertTrue(n.drain_until(lambda m: n.count("READY=1") >= 1, scaled(30)), n.messages)
        self.assertTrue(any(l.startswith("STATUS=") for m in n.messages for l in m.splitlines()))
        self.assertTrue(n.drain_until(lambda m: n.count("WATCHDOG=1") >= 3, scaled(5)), n.messages)
        d.proc.send_signal(signal.SIGTERM)
        self.assertTrue(n.drain_until(lambda m: n.count("STOPPING=1") >= 1, scaled(5)), n.messages)
        self.assertEqual(d.proc.wait(scaled(5)), 0)

    def test_socket_activation(self):
        src = self.data_copy("left")
        path = os.path.join(self.tmp, "activated.sock")
        lsock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        lsock.bind(path)
        lsock.listen(16)
        fd = lsock.fileno()
        d = Daemon(self.tmp, cli=["--source", "replay:" + src, "--pattern", PATTERN])
        d.socket = path  # the daemon's own --socket path stays unused
        d.argv = ["sh", "-c", 'LISTEN_PID=$$ LISTEN_FDS=1 exec "$@"', "sh"] + d.argv
        self.daemons.append(d)
        # fd 3 in the child is the listening socket (preexec runs before the fds
        # not in pass_fds are closed).
        d.start(preexec_fn=lambda: os.dup2(fd, 3), pass_fds=(3,))
        self.assertTrue(d.status()["ok"])
        self.assertFalse(os.path.exists(os.path.join(self.tmp, "control.sock")))
        self.assertEqual(d.stop(), 0)


class TestSigterm(Base):
    def test_sigterm_exits_zero_within_two_seconds(self):
        src = self.data_copy("left")
        d = self.daemon([{"name": "c", "source": "replay:" + src + "?fps=30&loop=1", "pattern": PATTERN,
                          "gate": "{ mode: none }"}])
        wait_until(lambda: d.camera()["views"] >= 5, 60, what="views (solves running)")
        t0 = time.monotonic()
        d.proc.send_signal(signal.SIGTERM)
        rc = d.proc.wait(scaled(10))
        elapsed = time.monotonic() - t0
        print(f"SIGTERM to exit: {elapsed:.3f} s (time x{time_scale():.1f})")
        self.assertEqual(rc, 0)
        self.assertLess(elapsed, scaled(2.0))
        self.assertFalse(os.path.exists(d.socket))


class TestReload(Base):
    def test_sighup_adds_removes_and_keeps(self):
        a, b = self.data_copy("a"), self.data_copy("b")
        cam_a = {"name": "a", "source": "replay:" + a + "?fps=30&loop=1", "pattern": PATTERN}
        cam_b = {"name": "b", "source": "replay:" + b + "?fps=30&loop=1", "pattern": PATTERN}
        d = self.daemon([cam_a])
        wait_until(lambda: d.camera("a")["frames"].get("delivered", 0) > 10, 30)
        before = d.camera("a")["frames"]["delivered"]

        d.write_config([cam_a, cam_b])
        d.proc.send_signal(signal.SIGHUP)
        wait_until(lambda: len(d.status()["cameras"]) == 2, 20, what="camera b to be added")
        self.assertEqual(d.status()["daemon"]["detection"]["cameras"], 2)
        # a kept running: its counters did not start over
        self.assertGreaterEqual(d.camera("a")["frames"]["delivered"], before)

        # a broken file is refused and the running configuration stays
        with open(d.config_path, "a") as f:
            f.write("bogus_key: 1\n")
        d.proc.send_signal(signal.SIGHUP)
        wait_until(lambda: "bogus_key" in d.tail(200), 10, what="the reload to refuse the broken file")
        self.assertEqual(sorted(c["name"] for c in d.status()["cameras"]), ["a", "b"])

        d.write_config([cam_b])
        d.proc.send_signal(signal.SIGHUP)
        wait_until(lambda: [c["name"] for c in d.status()["cameras"]] == ["b"], 20, what="camera a removed")
        self.assertEqual(d.status()["daemon"]["detection"]["cameras"], 1)  # a left the pool
        self.assertEqual(d.stop(), 0)


class TestCheckConfig(Base):
    def test_check_config(self):
        d = Daemon(self.tmp, config=[{"name": "x", "source": "replay:/nowhere", "pattern": PATTERN}])
        p = subprocess.run([ARGS.calibd, "--check-config", "--config", d.config_path], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr)
        with open(d.config_path, "a") as f:
            f.write("    colour: red\n")
        p = subprocess.run([ARGS.calibd, "--check-config", "--config", d.config_path], capture_output=True, text=True)
        self.assertEqual(p.returncode, 2)
        self.assertIn(d.config_path + ":", p.stderr)
        self.assertIn("colour", p.stderr)
        p = subprocess.run([ARGS.calibd, "--check-config", "--config", os.path.join(self.tmp, "missing.yaml")],
                           capture_output=True, text=True)
        self.assertEqual(p.returncode, 2)


class TestSlowJournal(Base):
    """The event loop never waits on the disk: with every journal fdatasync slowed
    to 2 s, `status` answers at once while views are being accepted."""

    def test_status_answers_while_the_journal_syncs_slowly(self):
        if not ARGS.slow_sync_shim or not os.path.exists(ARGS.slow_sync_shim):
            self.skipTest("needs the slow-fdatasync shim (--slow-sync-shim)")
        src = self.data_copy("left")
        log = os.path.join(self.tmp, "syncs.log")
        env = {"LD_PRELOAD": ARGS.slow_sync_shim, "CALIBD_SLOW_FDATASYNC_MS": "2000",
               "CALIBD_SLOW_FDATASYNC_LOG": log,
               # A sanitizer build accepts a preloaded library before its runtime.
               "ASAN_OPTIONS": os.environ.get("ASAN_OPTIONS", "") + ":verify_asan_link_order=0"}
        d = self.daemon([{"name": "left", "source": "replay:" + src + "?fps=10&loop=1", "pattern": PATTERN,
                          "gate": "{ mode: none }"}], env=env)
        wait_until(lambda: d.camera()["views"] >= 1, 60, what="a first view")
        views_before = d.camera()["views"]
        latencies = []
        for _ in range(200):
            t0 = time.monotonic()
            rep = raw_request(d.socket, {"v": 1, "cmd": "status"})
            latencies.append(time.monotonic() - t0)
            self.assertTrue(rep["ok"])
            time.sleep(0.03)
        views_after = rep["cameras"][0]["views"]
        with open(log) as f:
            syncs = len(f.readlines())
        latencies.sort()
        p99 = latencies[int(len(latencies) * 0.99) - 1]
        sys.stderr.write(f"status over 200 requests: median {latencies[100] * 1000:.1f} ms, "
                         f"p99 {p99 * 1000:.1f} ms, max {latencies[-1] * 1000:.1f} ms; views "
                         f"{views_before} -> {views_after}, {syncs} slow syncs\n")
        self.assertGreaterEqual(syncs, 2, "the journal's syncs did not go through the shim")
        self.assertGreaterEqual(views_after - views_before, 2, "views were not being accepted meanwhile")
        # 2 s per sync: the views accepted are paced by the disk, as they must be.
        self.assertLessEqual(views_after - views_before, 8)
        self.assertLess(p99, 0.050)


class TestFromDisk(Base):
    """With the camera away at start-up, status shows the views and the last
    calibration the state directory holds, marked as from disk."""

    def test_status_shows_the_state_directory_while_the_camera_is_away(self):
        src = self.data_copy("left")
        cams = [{"name": "left", "source": "replay:" + src, "pattern": PATTERN, "gate": "{ mode: none }"}]
        d = self.daemon(cams)
        before = self.wait_finished(d)
        self.assertFalse(before["from_disk"])
        d.stop()

        for f in os.listdir(src):
            os.unlink(os.path.join(src, f))
        d2 = self.daemon(cams)
        cam = wait_until(lambda: (lambda c: c if c["views"] == before["views"] else None)(d2.camera()), 30,
                         what="the journaled views")
        self.assertTrue(cam["from_disk"])
        self.assertEqual(cam["state"], "failed")  # the camera is away: nothing to open
        self.assertIsNotNone(cam["calibration"])
        self.assertAlmostEqual(cam["calibration"]["rms"], before["calibration"]["rms"], delta=1e-3)
        p = subprocess.run([ARGS.calibctl, "--socket", d2.socket, "status"], capture_output=True, text=True,
                           timeout=30)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("from disk", p.stdout)
        self.assertNotIn("calibration: none yet", p.stdout)


def read_png(path):
    """(width, height, rows of RGB bytes) of an 8-bit RGB PNG such as OpenCV writes."""
    with open(path, "rb") as f:
        data = f.read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat = 8, b""
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            width, height, depth, ctype = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and ctype == 2, f"depth {depth}, colour type {ctype}"
        elif kind == b"IDAT":
            idat += body
    raw, stride, rows = zlib.decompress(idat), width * 3, []
    prev = bytearray(stride)
    for y in range(height):
        start = y * (stride + 1)
        kind, line = raw[start], bytearray(raw[start + 1:start + 1 + stride])
        for i in range(stride):
            a = line[i - 3] if i >= 3 else 0
            b, c = prev[i], prev[i - 3] if i >= 3 else 0
            if kind == 1:
                line[i] = (line[i] + a) & 255
            elif kind == 2:
                line[i] = (line[i] + b) & 255
            elif kind == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif kind == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(line)
        prev = line
    return width, height, rows


def region_stats(rows, x0, y0, x1, y1):
    """Mean and standard deviation of the grey level, and the count of yellow pixels, in a box."""
    values, yellow = [], 0
    for y in range(y0, y1, 2):
        row = rows[y]
        for x in range(x0, x1, 2):
            r, g, b = row[3 * x], row[3 * x + 1], row[3 * x + 2]
            values.append((r + g + b) / 3)
            yellow += r > 150 and g > 150 and b < 100
    mean = sum(values) / len(values)
    sd = (sum((v - mean) ** 2 for v in values) / len(values)) ** 0.5
    return mean, sd, yellow * 4


class TestPictures(Base):
    def test_report_and_snapshot(self):
        src = self.data_copy("left")
        d = self.daemon([{"name": "left", "source": "replay:" + src, "pattern": PATTERN}])
        self.wait_finished(d)

        # report: calibctl writes it (no temporary file left), the daemon too
        png = os.path.join(self.tmp, "report.png")
        _, [rep], _ = d.ctl("report", png)
        self.assertEqual(rep["written"], png)
        self.assertEqual([f for f in os.listdir(self.tmp) if ".tmp." in f], [])
        self.assertGreater(os.path.getsize(png), 50000)
        png2 = os.path.join(self.tmp, "report2.png")
        _, [rep2], _ = d.ctl("report", "--daemon-writes", png2)
        self.assertEqual(os.path.getsize(png2), rep2["bytes"])
        width, height, rows = read_png(png)
        self.assertGreaterEqual(width, 1000)
        self.assertGreaterEqual(height, 700)
        # The maps fill the quadrants: coverage top left, uncertainty top right,
        # residuals bottom left; the background is the bottom-right corner's grey.
        bg = sum(rows[height - 2][3 * (width - 2):3 * (width - 1)]) / 3
        boxes = {"coverage": (0, 0), "uncertainty": (1, 0), "residuals": (0, 1)}
        for name, (qx, qy) in boxes.items():
            x0, y0 = qx * width // 2 + width // 8, qy * height // 2 + height // 8
            mean, sd, yellow = region_stats(rows, x0, y0, x0 + width // 4, y0 + height // 4)
            self.assertGreater(abs(mean - bg), 20, f"{name}: the map looks like the background")
            self.assertGreater(sd, 8, f"{name}: the map is one flat colour")
            if name == "residuals":
                self.assertGreater(yellow, 200, "no residual arrows")

        # snapshot: the detection and decision are drawn, not only the grey frame
        snap = os.path.join(self.tmp, "snap.png")
        d.ctl("snapshot", snap)
        width, height, rows = read_png(snap)
        coloured = sum(1 for row in rows[::2] for x in range(0, width, 2)
                       if abs(row[3 * x] - row[3 * x + 1]) > 30 or abs(row[3 * x + 1] - row[3 * x + 2]) > 30)
        self.assertGreater(coloured, 500, "the snapshot is a grey picture")
        # ...and the guidance's outline is drawn where the status says it is (the
        # replay ends short of done, so there is a guidance)
        guidance = d.camera()["assessment"]["guidance"]
        outline = guidance["outline_px"]
        self.assertEqual(len(outline), 4)

        def magenta_near(x, y):
            for yy in range(max(0, int(y) - 3), min(height, int(y) + 4)):
                for xx in range(max(0, int(x) - 3), min(width, int(x) + 4)):
                    r, g, b = rows[yy][3 * xx:3 * xx + 3]
                    if r > 180 and b > 180 and g < 150:
                        return True
            return False
        drawn = 0
        for i in range(4):
            (x0, y0), (x1, y1) = outline[i], outline[(i + 1) % 4]
            mx, my = (x0 + x1) / 2, (y0 + y1) / 2
            drawn += 0 <= mx < width and 0 <= my < height and magenta_near(mx, my)
        self.assertGreaterEqual(drawn, 3, f"the outline {outline} is not on the snapshot")

        # status: the new fields, and the human rendering carries no raw JSON
        cam = d.camera()
        self.assertIsInstance(cam["last_frame"]["sequence"], int)
        self.assertIn(cam["last_frame"]["decision"], ("done", "no_board", "low_gain", "duplicate", "gain",
                                                      "coverage", "moving", "blurry", "partial", "timeout",
                                                      "off_grid", "all", "forced", "averaged"))
        u = cam["assessment"]["uncertainty"]
        self.assertEqual(len(u["values"]), u["grid"][1])
        self.assertTrue(all(len(r) == u["grid"][0] for r in u["values"]))
        p = subprocess.run([ARGS.calibctl, "--socket", d.socket, "status"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr)
        for c in "{}[]":
            self.assertNotIn(c, p.stdout, p.stdout)


def main():
    global ARGS
    ap = argparse.ArgumentParser()
    ap.add_argument("--calibd", required=True)
    ap.add_argument("--calibctl", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--slow-sync-shim", default=None, help="LD_PRELOAD library that slows fdatasync")
    ARGS, rest = ap.parse_known_args()
    ARGS.data = os.path.join(ARGS.data, "opencv-left") if os.path.isdir(os.path.join(ARGS.data, "opencv-left")) \
        else ARGS.data
    unittest.main(argv=[sys.argv[0], "-v"] + rest)


if __name__ == "__main__":
    main()
