#!/usr/bin/env python3
"""Checks how the code logs; fails on any of:

- a log call whose format string starts with a hand-typed prefix: a component's
  name ("v4l2: ", "replay: ", "control socket: ", ...) or a bracketed one
  ("[{}] ", "[front] "). The logger's name is the prefix (drivers/common/component_log.h,
  daemon/logging.cpp) and a camera's name comes from logs::CameraLog;
- a call of spdlog's default logger (spdlog::info(...), ...) outside
  daemon/logging.cpp: every component logs through its own logger;
- a file in core/ that includes spdlog or component_log.h: core never logs.

    check_log_calls.py [--root DIR] [FOLDER...]

FOLDERs are relative to --root (default: the checkout this script is in); without
any, core/ drivers/ daemon/ and pipeline/ (where present) are checked.
"""
import argparse
import os
import re
import sys

SOURCE_EXTS = (".cpp", ".cc", ".cxx", ".h", ".hpp", ".hh")
DEFAULT_FOLDERS = ("core", "drivers", "daemon", "pipeline")
LEVELS = r"(?:trace|debug|info|warn|error|critical|log)"
# What names a component in a message: the components' names and the older
# spellings of them.
COMPONENT_WORDS = ("v4l2", "libcamera", "replay", "pipeline", "daemon", "web", "socket", "control socket",
                   "control", "calibd")
# A call on a logger: spdlog::info(, logs::v4l2().warn(, log_.error(, logger->debug(,
# then (after spdlog::log's or CameraLog::log's level argument, if any) the format string.
LOG_CALL_RE = re.compile(
    r"(?P<callee>spdlog::|logs::\w+\(\)\s*\.|\b\w*[lL]og(?:ger)?_?\s*(?:\.|->))"
    r"(?P<level>" + LEVELS + r")\s*\(\s*(?:[\w:]+\s*,\s*)?\"(?P<format>(?:\\.|[^\"\\])*)\"")
DEFAULT_LOGGER_RE = re.compile(r"\bspdlog::(?:trace|debug|info|warn|error|critical|log)\s*\(")
CORE_INCLUDE_RE = re.compile(r"#\s*include\s*[<\"](?:spdlog/[^>\"]*|component_log\.h)[>\"]")
# The one file that sets the loggers up (and may use spdlog's own calls there).
LOGGING_SETUP = os.path.join("daemon", "logging.cpp")


def hand_typed_prefix(fmt):
    """The prefix a format string starts with by hand, or None."""
    if fmt.startswith("["):
        end = fmt.find("]")
        return fmt[:end + 1] if end >= 0 else "["
    lowered = fmt.lower()
    for word in sorted(COMPONENT_WORDS, key=len, reverse=True):
        if lowered.startswith(word + ":"):
            return fmt[:len(word) + 1]
    return None


def line_of(text, pos):
    return text.count("\n", 0, pos) + 1


def without_comments(text):
    """The text with // and /* */ comments blanked (string literals kept), lines kept."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append(text[i:j + 1])
            i = j + 1
        elif c == "'" and i + 2 < n:
            j = text.find("'", i + 1 + (text[i + 1] == "\\"))
            j = n if j < 0 else j
            out.append(text[i:j + 1])
            i = j + 1
        elif text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("\n" * text.count("\n", i, j))
            i = j
        else:
            out.append(c)
            i += 1
    return "".join(out)


def problems_in(path, rel):
    """(line, message) for each problem of the file at `path` (`rel` from the root)."""
    with open(path, encoding="utf-8", errors="replace") as f:
        text = without_comments(f.read())
    found = []
    for m in LOG_CALL_RE.finditer(text):
        prefix = hand_typed_prefix(m.group("format"))
        if prefix:
            found.append((line_of(text, m.start()),
                          f"log message starts with the hand-typed prefix '{prefix}': the logger's name "
                          "is the prefix, logs::CameraLog puts the camera in"))
    if os.path.normpath(rel) != LOGGING_SETUP:
        for m in DEFAULT_LOGGER_RE.finditer(text):
            found.append((line_of(text, m.start()),
                          "logs through spdlog's default logger: use the component's (drivers/common/component_log.h)"))
    if rel.split(os.sep)[0] == "core":
        for m in CORE_INCLUDE_RE.finditer(text):
            found.append((line_of(text, m.start()), "core/ never logs: no spdlog, no component_log.h"))
    return sorted(found)


def source_files(root, folders):
    for folder in folders:
        for dirpath, _, names in os.walk(os.path.join(root, folder)):
            for name in sorted(names):
                if name.endswith(SOURCE_EXTS):
                    path = os.path.join(dirpath, name)
                    yield path, os.path.relpath(path, root)


def main(argv):
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=os.path.dirname(here))
    parser.add_argument("folders", nargs="*")
    args = parser.parse_args(argv)
    folders = args.folders or [f for f in DEFAULT_FOLDERS if os.path.isdir(os.path.join(args.root, f))]
    count = 0
    for path, rel in source_files(args.root, folders):
        for line, message in problems_in(path, rel):
            print(f"{rel}:{line}: {message}")
            count += 1
    print(f"{count} problem(s) with log calls in {', '.join(folders)}")
    return 1 if count else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
