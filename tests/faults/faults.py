#!/usr/bin/env python3
"""Fault injection against a running calibd.

    faults.py --calibd BIN --data DIR kill9 [--rounds N] [--seed S]
    faults.py --calibd BIN --data DIR disk-full
    faults.py --calibd BIN --data DIR read-only

kill9: the daemon runs a paced, looping replay with every view accepted; a watch
client records each view_accepted id, a client saves (and now and then discards)
all the time, and the daemon is killed with SIGKILL after a random delay (every
third round while a save is outstanding), then
restarted on the same state directory. Every round checks that the output YAML
is absent or complete, that the journal loads, and that no reported view is lost.

disk-full / read-only: the state directory is a 64 KiB tmpfs that fills up, or a
read-only mount; the daemon must keep capturing, report persist_error in
`status`, and stay up. Exit 77 (skip) when mounting is not permitted.
"""
import argparse
import glob
import os
import random
import shutil
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from harness import (SKIP, Daemon, Failure, Watcher, camera_yaml, check_opencv_yaml, data_copy,  # noqa: E402
                     error_lines, request, scaled, wait_until)

# Beyond this many views a round starts with a reset, so the solves stay short.
MAX_VIEWS = 40


class Saver(threading.Thread):
    """Saves as often as it can; every few saves discards the oldest reported view."""

    def __init__(self, daemon, watcher, rng):
        super().__init__(daemon=True)
        self.d = daemon
        self.watcher = watcher
        self.rng = rng
        self.stop_flag = threading.Event()
        self.lock = threading.Lock()
        self.in_flight = None        # "save" / "discard" while a request is outstanding
        self.saves_ok = 0
        self.saves_refused = 0       # not_ready before the first calibration
        self.discarded = set()       # discard acknowledged
        self.maybe_discarded = set() # discard sent, killed before the reply
        self.error = None

    def run(self):
        n = 0
        while not self.stop_flag.is_set():
            n += 1
            seen = self.watcher.seen()
            if n % 7 == 0 and seen:
                victim = next((v for v in seen if v not in self.discarded), None)
                if victim is not None:
                    self.call("discard", {"view": victim}, victim)
            else:
                self.call("save", {}, None)
            time.sleep(self.rng.uniform(0.0, 0.05))

    def call(self, cmd, args, victim):
        with self.lock:
            self.in_flight = cmd
            if victim is not None:
                self.maybe_discarded.add(victim)
        try:
            rep = request(self.d.socket, dict({"v": 1, "cmd": cmd}, **args), timeout=30)
        except OSError:
            return  # the daemon is gone: the request stays "in flight"
        if rep is None:
            return
        with self.lock:
            self.in_flight = None
            if cmd == "save":
                if rep.get("ok"):
                    self.saves_ok += 1
                elif rep.get("error", {}).get("code") in ("not_ready",):
                    self.saves_refused += 1
                else:
                    self.error = f"save failed: {rep}"
            elif cmd == "discard":
                self.maybe_discarded.discard(victim)
                if rep.get("ok"):
                    self.discarded.add(victim)
                # bad_request: already gone (discarded in an earlier round), fine


def kill_now(d, saver, rng, aim_at_save):
    """Kills the daemon, returning the request in flight then. Aimed at a save,
    it waits (up to 5 s) for a save to be outstanding, then kills within the next
    few milliseconds: a save's write, fsync and rename take about that long, so
    the kill lands inside one by construction, not by luck."""
    end = time.monotonic() + (5.0 if aim_at_save else 0.0)
    while True:
        with saver.lock:
            if not aim_at_save or saver.in_flight == "save" or time.monotonic() > end:
                break
        time.sleep(0.0005)
    if aim_at_save:
        time.sleep(rng.uniform(0.0, 0.004))
    with saver.lock:
        in_flight = saver.in_flight
        d.kill9()
    return in_flight


def check_outputs(paths, counts):
    for p in paths:
        if os.path.islink(p) or (os.path.exists(p) and not os.path.isfile(p)):
            raise Failure(f"{p} is not a regular file")
        if os.path.exists(p):
            check_opencv_yaml(p)
            counts["yaml_checked"] += 1
        else:
            counts["yaml_absent"] += 1
        stray = glob.glob(p + ".tmp.*")
        counts["stray_tmp"] = max(counts["stray_tmp"], len(stray))


def kill9(args):
    rng = random.Random(args.seed)
    work = tempfile.mkdtemp(prefix="calibd-kill9-")
    src = data_copy(args.data, os.path.join(work, "left"))
    out = os.path.join(work, "left.yaml")
    d = Daemon(args.calibd, work, [camera_yaml("left", f"replay:{src}?fps={args.fps}&loop=1", out)],
               log_level="debug")
    expected = set()        # every id seen in a view_accepted event, not discarded since
    discarded = set()
    maybe = set()
    every_view = set()
    counts = dict(rounds=0, distinct_views=0, views_checked=0, kills_during_save=0, kills_during_discard=0, saves_ok=0,
                  discards=0, resets=0, yaml_checked=0, yaml_absent=0, stray_tmp=0, torn_tails=0)
    calib_state = None
    try:
        for rnd in range(args.rounds):
            d.start()
            # The journal loads (views answers) and keeps every reported view.
            def restored():
                rep = d.request("views")
                if not rep or not rep.get("ok"):
                    return None
                ids = {v["id"] for v in rep["views"]}
                return ids if expected - maybe <= ids else None
            try:
                ids = wait_until(restored, 60, step=0.1, what="the views to be restored")
            except Failure:
                rep = d.request("views")
                have = {v["id"] for v in rep["views"]} if rep and rep.get("ok") else set()
                raise Failure(f"round {rnd}: views lost after kill -9: {sorted(expected - maybe - have)} "
                              f"(journal has {sorted(have)})\n{d.tail()}")
            lost_discards = (discarded & ids)
            if lost_discards:
                raise Failure(f"round {rnd}: acknowledged discards came back: {sorted(lost_discards)}")
            counts["views_checked"] += len(expected - maybe)
            st = d.request("status")
            cam = st["cameras"][0]
            if cam.get("persist_error"):
                raise Failure(f"round {rnd}: persist_error {cam['persist_error']}")
            if calib_state is None and cam.get("identity"):
                calib_state = os.path.join(d.state, cam["identity"], "calibration.yaml")
            check_outputs([out] + ([calib_state] if calib_state else []), counts)
            if len(ids) > MAX_VIEWS or cam["state"] == "done":
                rep = d.request("reset")
                if not rep or not rep.get("ok"):
                    raise Failure(f"reset failed: {rep}")
                counts["resets"] += 1
                expected.clear()
                discarded.clear()
                maybe.clear()

            w = Watcher(d.socket)
            w.start()
            w.ready.wait(scaled(10))
            saver = Saver(d, w, rng)
            saver.start()
            time.sleep(rng.uniform(args.min_delay, args.max_delay))
            in_flight = kill_now(d, saver, rng, aim_at_save=rnd % 3 == 2)
            saver.stop_flag.set()
            w.join(scaled(10))
            saver.join(scaled(40))
            if saver.error:
                raise Failure(f"round {rnd}: {saver.error}")
            counts["rounds"] += 1
            counts["kills_during_save"] += in_flight == "save"
            counts["kills_during_discard"] += in_flight == "discard"
            counts["saves_ok"] += saver.saves_ok
            counts["discards"] += len(saver.discarded)
            expected |= set(w.seen())
            every_view |= set(w.seen())
            counts["distinct_views"] = len(every_view)
            expected -= saver.discarded
            discarded |= saver.discarded
            maybe = (maybe | saver.maybe_discarded) - saver.discarded
            # Right after the crash, before anything rewrites them.
            check_outputs([out] + ([calib_state] if calib_state else []), counts)
            print(f"round {rnd + 1}/{args.rounds}: {len(w.seen())} views reported, {saver.saves_ok} saves, "
                  f"killed {'during ' + in_flight if in_flight else 'between requests'}", flush=True)
        # A last start: everything still there, then a clean stop.
        d.start()
        wait_until(lambda: expected - maybe <= {v["id"] for v in d.request("views")["views"]}, 60,
                   what="the views after the last round")
        counts["views_checked"] += len(expected - maybe)
        rc = d.stop()
        if rc != 0:
            raise Failure(f"calibd exited with {rc} on SIGTERM")
        with open(d.log_path, "rb") as f:
            log = f.read().decode(errors="replace")
        counts["torn_tails"] = log.count("view journal:") - log.count("will not survive")
        if "will not survive" in log:
            raise Failure("a view journal failed to load:\n" + "\n".join(
                l for l in log.splitlines() if "will not survive" in l))
        errors = error_lines(d.log_path)
        if errors:
            raise Failure(f"{len(errors)} error lines in the log, first: {errors[0]}")
        print("kill9: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
        if counts["kills_during_save"] == 0 and args.rounds >= 20:
            raise Failure("no kill landed during a save: the test did not exercise it")
        shutil.rmtree(work, ignore_errors=True)
        return 0
    except Failure:
        if d.alive():
            d.kill9()
        sys.stderr.write(f"work directory kept: {work}\n--- log tail\n{d.tail(60)}\n")
        raise


def mount(args_list):
    p = subprocess.run(["mount"] + args_list, capture_output=True, text=True)
    return p.returncode == 0, p.stderr.strip()


def umount(path):
    subprocess.run(["umount", "-l", path], capture_output=True)


def persist_test(args, mode):
    work = tempfile.mkdtemp(prefix=f"calibd-{mode}-")
    state = os.path.join(work, "state")
    os.makedirs(state)
    mounted = []
    try:
        if mode == "disk-full":
            ok, why = mount(["-t", "tmpfs", "-o", "size=64k,mode=0755", "tmpfs", state])
            if not ok:
                print(f"SKIP: cannot mount a tmpfs ({why})")
                return SKIP
            mounted.append(state)
            # Fill it up, leaving nothing for the journal.
            f = open(os.path.join(state, "filler"), "wb", buffering=0)
            try:
                while True:
                    f.write(b"\0" * 4096)
            except OSError:
                pass
            finally:
                f.close()
            free = os.statvfs(state)
            if free.f_bavail != 0:
                raise Failure(f"the tmpfs still has {free.f_bavail} free blocks")
        else:
            ok, why = mount(["-t", "tmpfs", "-o", "size=1m", "tmpfs", state])
            if not ok:
                print(f"SKIP: cannot mount a tmpfs ({why})")
                return SKIP
            mounted.append(state)
            ok, why = mount(["-o", "remount,ro", state])
            if not ok:
                print(f"SKIP: cannot remount read-only ({why})")
                return SKIP
            try:
                open(os.path.join(state, "probe"), "w").close()
                print("SKIP: the read-only mount still accepts writes")
                return SKIP
            except OSError:
                pass
        src = data_copy(args.data, os.path.join(work, "left"))
        d = Daemon(args.calibd, work, [camera_yaml("left", f"replay:{src}?fps={args.fps}&loop=1")], state_dir=state)
        d.start()
        try:
            def erroring():
                cam = d.request("status")["cameras"][0]
                return cam if cam.get("persist_error") and cam["views"] >= 3 else None
            cam = wait_until(erroring, 90, step=0.2, what="persist_error with views accepted")
            first = cam["frames"]["processed"]
            views = cam["views"]
            time.sleep(args.hold)
            cam = d.request("status")["cameras"][0]
            if not d.alive():
                raise Failure("calibd died")
            if cam["frames"]["processed"] <= first:
                raise Failure(f"capture stopped: {first} -> {cam['frames']['processed']} frames")
            if not cam.get("persist_error"):
                raise Failure(f"persist_error went away on a full/read-only state dir: {cam}")
            if cam["state"] not in ("capturing", "done"):
                raise Failure(f"camera state {cam['state']}")
            # Save to a writable place still works; calibrate still answers.
            rep = d.request("calibrate", timeout=60)
            if not rep.get("ok"):
                raise Failure(f"calibrate failed: {rep}")
            rep = d.request("save", path=os.path.join(work, "out.yaml"))
            if not rep.get("ok"):
                raise Failure(f"save to a writable path failed: {rep}")
            check_opencv_yaml(os.path.join(work, "out.yaml"))
            # A save into the broken state dir is refused with io_error, not a crash.
            rep = d.request("save", path=os.path.join(state, "out.yaml"))
            if rep.get("ok") or rep["error"]["code"] != "io_error":
                raise Failure(f"save into {mode} dir: expected io_error, got {rep}")
            if mode == "disk-full" and "No space left" not in cam["persist_error"]:
                raise Failure(f"persist_error does not say the disk is full: {cam['persist_error']!r}")
            with open(d.log_path, "rb") as f:
                log = f.read().decode(errors="replace")
            reason = "No space left on device" if mode == "disk-full" else "Read-only file system"
            if reason not in log:
                raise Failure(f"the log never names the cause ({reason!r})")
            print(f"{mode}: persist_error {cam['persist_error']!r}; views {views} -> {cam['views']}, "
                  f"frames {first} -> {cam['frames']['processed']}, still {cam['state']}")
            rc = d.stop()
            if rc != 0:
                raise Failure(f"calibd exited with {rc} on SIGTERM")
        except Failure:
            if d.alive():
                d.kill9()
            sys.stderr.write(f"--- log tail\n{d.tail(60)}\n")
            raise
        return 0
    finally:
        for m in mounted:
            umount(m)
        shutil.rmtree(work, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calibd", required=True)
    ap.add_argument("--data", required=True, help="replay images (9x6 board)")
    ap.add_argument("--fps", type=int, default=30)
    sub = ap.add_subparsers(dest="test", required=True)
    k = sub.add_parser("kill9")
    k.add_argument("--rounds", type=int, default=30)
    k.add_argument("--seed", type=int, default=int(time.time()))
    k.add_argument("--min-delay", type=float, default=0.2)
    k.add_argument("--max-delay", type=float, default=2.5)
    for name in ("disk-full", "read-only"):
        s = sub.add_parser(name)
        s.add_argument("--hold", type=float, default=3.0, help="seconds to keep capturing after the error")
    args = ap.parse_args()
    try:
        if args.test == "kill9":
            print(f"seed {args.seed}", flush=True)
            return kill9(args)
        return persist_test(args, args.test)
    except Failure as e:
        print(f"FAIL: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
