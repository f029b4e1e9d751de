#!/usr/bin/env python3
"""The log-call checker on a fixture whose bad calls are marked: hand-typed
component and camera prefixes, spdlog's default logger, calls over several lines,
and look-alikes in comments and strings that are not calls."""
import os
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "scripts"))
import check_log_calls as clc  # noqa: E402

FIXTURE = os.path.join(HERE, "fixture_log_calls.h")


class TestLogCalls(unittest.TestCase):
    def test_every_bad_call_found_on_its_line(self):
        with open(FIXTURE, encoding="utf-8") as f:
            lines = f.read().split("\n")
        expected = [number for number, line in enumerate(lines, 1) if "// BAD" in line]
        found = [line for line, _ in clc.problems_in(FIXTURE, os.path.join("drivers", "fixture.h"))]
        self.assertEqual(sorted(set(found)), sorted(set(expected)))
        self.assertEqual(len(found), len(expected))

    def test_prefixes(self):
        self.assertEqual(clc.hand_typed_prefix("v4l2: opened {}"), "v4l2:")
        self.assertEqual(clc.hand_typed_prefix("control socket: refused"), "control socket:")
        self.assertEqual(clc.hand_typed_prefix("[{}] {}"), "[{}]")
        self.assertIsNone(clc.hand_typed_prefix("{}: short frame"))
        self.assertIsNone(clc.hand_typed_prefix("opened {}"))

    def test_core_must_not_log(self):
        with tempfile.TemporaryDirectory() as root:
            os.makedirs(os.path.join(root, "core"))
            with open(os.path.join(root, "core", "a.cpp"), "w") as f:
                f.write('#include "component_log.h"\n#include <spdlog/spdlog.h>\n#include <string>\n')
            found = clc.problems_in(os.path.join(root, "core", "a.cpp"), os.path.join("core", "a.cpp"))
            self.assertEqual([line for line, _ in found], [1, 2])

    def test_only_the_logging_setup_uses_spdlogs_own_calls(self):
        with tempfile.TemporaryDirectory() as root:
            path = os.path.join(root, "x.cpp")
            with open(path, "w") as f:
                f.write('spdlog::set_level(l);\nspdlog::warn("x {}", 1);\n')
            self.assertEqual([l for l, _ in clc.problems_in(path, os.path.join("daemon", "logging.cpp"))], [])
            self.assertEqual([l for l, _ in clc.problems_in(path, os.path.join("daemon", "daemon.cpp"))], [2])


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0], "-v"])
