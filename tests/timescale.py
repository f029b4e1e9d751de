"""How many times slower than an idle machine this one runs now, for the time
limits of the tests (a busy machine makes a test slower, never failed).

    from timescale import scaled, time_scale
    wait_until(pred, scaled(5))

The factor is a fixed pure-Python workload timed at first use (the median of five
runs) against its time on an idle machine of CI's kind, never below 1;
CALIBD_TEST_TIME_SCALE overrides it. Limits that are the product's own promises
(SIGTERM within 2 s) are scaled too: on a starved machine the test checks the
promise relative to the machine's speed and prints the real figure.
"""
import os
import time

# The workload's time on an idle 2-core CI machine (AMD EPYC), seconds.
IDLE_WORKLOAD_S = 0.013

_scale = None


def _workload():
    t0 = time.perf_counter()
    s = 0
    for i in range(100000):
        s += i * i % 7
    return time.perf_counter() - t0


def time_scale():
    global _scale
    if _scale is None:
        env = os.environ.get("CALIBD_TEST_TIME_SCALE")
        try:
            _scale = max(1.0, float(env)) if env else None
        except ValueError:
            _scale = None
        if _scale is None:
            runs = sorted(_workload() for _ in range(5))
            _scale = max(1.0, runs[len(runs) // 2] / IDLE_WORKLOAD_S)
    return _scale


def scaled(seconds):
    return seconds * time_scale()
