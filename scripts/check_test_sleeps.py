#!/usr/bin/env python3
"""Fails when a test file sleeps for a fixed time over --max-ms (default 100 ms).

    check_test_sleeps.py [--max-ms N] [--root DIR] FILE...

A test that needs something to happen waits for it, with a deadline
(tests/wait_for.h); a fixed sleep makes every run pay for the slowest machine
and still fails on a slower one. Only literal durations count: sleep_for(1s),
sleep_for(std::chrono::milliseconds(800)), usleep(200000), sleep(2) in C++, and
time.sleep(0.5) in Python. A sleep by a variable (a poll step, a pause the test
varies) is not a fixed wait and is left alone. The headers a file includes with
quotes, when they sit beside it or under tests/, are checked too. Comments are
skipped; string literals are not parsed, so a sleep spelled in a string counts.
"""
import argparse
import os
import re
import sys

# Seconds per unit, for std::chrono's types and literal suffixes.
CHRONO_TYPES = {"nanoseconds": 1e-9, "microseconds": 1e-6, "milliseconds": 1e-3, "seconds": 1.0,
                "minutes": 60.0, "hours": 3600.0}
SUFFIXES = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0, "min": 60.0, "h": 3600.0}
NUM = r"(?P<num>\d[\d']*(?:\.\d*)?|\.\d+)"

CPP_PATTERNS = [
    # sleep_for(std::chrono::milliseconds(800)), sleep_for(seconds{ 1 })
    (re.compile(r"\bsleep_for\s*\(\s*(?:std\s*::\s*)?(?:chrono\s*::\s*)?(?P<unit>" +
                "|".join(CHRONO_TYPES) + r")\s*[({]\s*" + NUM + r"\s*[)}]\s*\)"), None),
    # sleep_for(1500ms), sleep_for(1s)
    (re.compile(r"\bsleep_for\s*\(\s*" + NUM + r"\s*(?P<suffix>ns|us|ms|s|min|h)\s*\)"), None),
    (re.compile(r"\busleep\s*\(\s*" + NUM + r"\s*\)"), 1e-6),
    (re.compile(r"(?<![\w.:>])sleep\s*\(\s*" + NUM + r"\s*\)"), 1.0),
]
PY_PATTERNS = [
    (re.compile(r"(?<![\w])(?:time\s*\.\s*)?sleep\s*\(\s*" + NUM + r"\s*\)"), 1.0),
]
INCLUDE_RE = re.compile(r'^\s*#\s*include\s*"([^"]+)"', re.MULTILINE)


def strip_comments(text, python):
    """The text with comments blanked out, newlines kept (so line numbers hold)."""
    if python:
        return re.sub(r"#[^\n]*", "", text)
    blank = lambda m: re.sub(r"[^\n]", " ", m.group(0))
    return re.sub(r"//[^\n]*|/\*.*?\*/", blank, text, flags=re.DOTALL)


def seconds_of(match, scale):
    value = float(match.group("num").replace("'", ""))
    groups = match.groupdict()
    if groups.get("unit"):
        return value * CHRONO_TYPES[groups["unit"]]
    if groups.get("suffix"):
        return value * SUFFIXES[groups["suffix"]]
    return value * scale


def fixed_sleeps(path, max_ms):
    """(line, milliseconds, text) of each fixed sleep over max_ms in one file."""
    python = path.endswith(".py")
    with open(path, encoding="utf-8", errors="replace") as f:
        raw = f.read()
    text = strip_comments(raw, python)
    lines = raw.splitlines()
    found = []
    for pattern, scale in PY_PATTERNS if python else CPP_PATTERNS:
        for m in pattern.finditer(text):
            ms = seconds_of(m, scale) * 1000.0
            if ms > max_ms:
                line = text.count("\n", 0, m.start()) + 1
                found.append((line, ms, lines[line - 1].strip()))
    return sorted(found)


def with_local_headers(files, root):
    """The files and the quoted headers they include from beside them or tests/."""
    seen, todo = [], list(files)
    while todo:
        path = os.path.normpath(todo.pop(0))
        if path in seen or not os.path.isfile(path):
            continue
        seen.append(path)
        if path.endswith(".py"):
            continue
        with open(path, encoding="utf-8", errors="replace") as f:
            for name in INCLUDE_RE.findall(f.read()):
                for base in (os.path.dirname(path), os.path.join(root, "tests")):
                    candidate = os.path.join(base, name)
                    if os.path.isfile(candidate):
                        todo.append(candidate)
                        break
    return seen


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-ms", type=float, default=100.0)
    ap.add_argument("--root", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    ap.add_argument("files", nargs="+")
    args = ap.parse_args()
    files = with_local_headers(args.files, args.root)
    bad = 0
    for path in files:
        for line, ms, text in fixed_sleeps(path, args.max_ms):
            print(f"{os.path.relpath(path, args.root)}:{line}: sleeps {ms:g} ms: {text}")
            bad += 1
    if bad:
        print(f"{bad} fixed sleep(s) over {args.max_ms:g} ms: wait for the condition instead "
              "(tests/wait_for.h), or make the component's time an option the test sets short")
        return 1
    print(f"{len(files)} files, no fixed sleep over {args.max_ms:g} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
