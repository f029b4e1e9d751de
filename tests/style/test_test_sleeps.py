#!/usr/bin/env python3
"""The fixed-sleep check on fixtures whose sleeps over 100 ms are marked."""
import os
import re
import sys
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "scripts"))
import check_test_sleeps as cts  # noqa: E402


def marked(path):
    """{line: ms} of the lines marked FOUND in a fixture."""
    with open(path) as f:
        return {n: float(m.group(1)) for n, line in enumerate(f, 1) if (m := re.search(r"FOUND (\d+)", line))}


class TestFixedSleeps(unittest.TestCase):
    def check(self, name):
        path = os.path.join(HERE, name)
        found = {line: round(ms, 6) for line, ms, _ in cts.fixed_sleeps(path, 100.0)}
        self.assertEqual(found, marked(path))

    def test_cpp(self):
        self.check("fixture_sleeps.cpp")

    def test_python(self):
        self.check("fixture_sleeps.py")

    def test_a_higher_limit_lets_more_pass(self):
        found = cts.fixed_sleeps(os.path.join(HERE, "fixture_sleeps.cpp"), 1000.0)
        self.assertEqual(sorted(ms for _, ms, _ in found), [1500.0, 2000.0, 3000.0])


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0], "-v"])
