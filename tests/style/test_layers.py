#!/usr/bin/env python3
"""The layering check on small trees whose breaches are known, then on the project."""
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(HERE, "..", "..", "scripts")
sys.path.insert(0, SCRIPTS)
import check_layers  # noqa: E402


def tree(files):
    root = tempfile.mkdtemp()
    for rel, text in files.items():
        path = os.path.join(root, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            f.write(text)
    return root


def breaches(root):
    return (list(check_layers.include_breaches(root)) + list(check_layers.json_breaches(root)) +
            list(check_layers.cmake_breaches(root)))


GOOD = {
    "core/camera.h": "#pragma once\n",
    "drivers/source.h": '#include "camera.h"\n',
    "pipeline/pipeline.h": '#include "source.h"\n#include "camera.h"\n#include "calibd_version.h"\n',
    "protocol/protocol.h": "#pragma once\n",
    "protocol/payloads.h": '#include "pipeline.h"\n#include "protocol.h"\n',
    "daemon/daemon.h": '#include "payloads.h"\n#include "pipeline.h"\n',
    "daemon/calibctl/client.h": '#include "protocol.h"\n#include "render.h"\n#include "atomic_file.h"\n',
    "daemon/calibctl/render.h": "#pragma once\n",
    "core/atomic_file.h": "#pragma once\n",
    "pipeline/CMakeLists.txt": "add_library(p STATIC a.cpp)\n",
}


class TestLayers(unittest.TestCase):
    def test_a_tree_that_keeps_its_layers_passes(self):
        self.assertEqual(breaches(tree(GOOD)), [])

    def test_an_include_from_a_layer_above_fails(self):
        for rel, inc in (("core/camera.h", "source.h"), ("drivers/source.h", "pipeline.h"),
                         ("pipeline/pipeline.h", "payloads.h"), ("protocol/protocol.h", "daemon.h")):
            files = dict(GOOD)
            files[rel] = f'#include "{inc}"\n'
            found = breaches(tree(files))
            self.assertEqual(len(found), 1, (rel, inc, found))
            self.assertIn(rel, found[0])

    def test_calibctl_includes_the_protocol_only(self):
        files = dict(GOOD)
        files["daemon/calibctl/client.h"] = '#include "daemon.h"\n#include "camera.h"\n'
        self.assertEqual(len(breaches(tree(files))), 2)

    def test_json_in_a_public_pipeline_header_fails(self):
        files = dict(GOOD)
        files["pipeline/pipeline.h"] = "#include <nlohmann/json.hpp>\n// nlohmann in a comment is fine\n"
        found = breaches(tree(files))
        self.assertEqual(len(found), 1, found)
        self.assertIn("pipeline.h:1", found[0])

    def test_a_source_of_another_folder_in_the_pipeline_fails(self):
        files = dict(GOOD)
        files["pipeline/CMakeLists.txt"] = "add_library(p STATIC a.cpp ${PROJECT_SOURCE_DIR}/daemon/x.cpp)\n"
        self.assertEqual(len(breaches(tree(files))), 1)

    def test_the_project_keeps_its_layers(self):
        run = subprocess.run([sys.executable, os.path.join(SCRIPTS, "check_layers.py")],
                             capture_output=True, text=True)
        self.assertEqual(run.returncode, 0, run.stdout + run.stderr)


if __name__ == "__main__":
    unittest.main()
