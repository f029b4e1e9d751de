#!/usr/bin/env python3
"""The function-length scanner on a fixture whose functions' lengths are known:
multi-line signatures, lambdas, member functions defined in a class, initializer
lists, braces inside strings, characters, comments, raw strings and macros."""
import os
import sys
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "scripts"))
import check_function_length as cfl  # noqa: E402


class TestScanner(unittest.TestCase):
    def setUp(self):
        found = cfl.functions_in(os.path.join(HERE, "fixture_functions.h"))
        self.lengths = {name: last - first + 1 for name, first, last in found}

    def test_every_function_found_with_its_length(self):
        self.assertEqual(self.lengths, {
            "Holder::Holder": 3,
            "Holder::memberEightyTwo": 82,
            "Holder::memberShort": 1,
            "fixture::Holder::multiLineEightySix": 86,
            "eighty": 80,
            "operator==": 3,
            "trailingEightyOne": 81,
        })

    def test_long_ones_fail_unless_allowed(self):
        long_ones = sorted(n for n, length in self.lengths.items() if length > 80)
        self.assertEqual(long_ones, ["Holder::memberEightyTwo", "fixture::Holder::multiLineEightySix",
                                     "trailingEightyOne"])


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0], "-v"])
