#!/usr/bin/env python3
"""Each layer includes only the layers below it: core < drivers < pipeline < protocol <
daemon. A file's layer is its top-level folder; a quoted #include is resolved to the
header of that name in the tree (the generated ones, calibd_version.h and the like, are
no layer's). calibctl (daemon/calibctl/) is a client: it includes only the protocol, the
atomic file writer and its own headers. The pipeline's public headers (pipeline.h,
pipeline_events.h, pipeline_status.h) name no JSON type, and the pipeline's and calibctl's
CMakeLists compile only their own folders' sources.

    check_layers.py [--root DIR]    exit 0 when all hold, 1 with one line per breach
"""
import argparse
import os
import re
import sys

LAYERS = ("core", "drivers", "pipeline", "protocol", "daemon")
CALIBCTL = os.path.join("daemon", "calibctl")
CALIBCTL_MAY_INCLUDE = {"atomic_file.h"}
PUBLIC_PIPELINE = ("pipeline.h", "pipeline_events.h", "pipeline_status.h")
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)
SOURCE_IN_OTHER_FOLDER = re.compile(r"\$\{(PROJECT_SOURCE_DIR|CMAKE_SOURCE_DIR)\}/[^ )]*\.(cpp|c)\b|\.\./[^ )]*\.(cpp|c)\b")


def sources(root):
    for layer in LAYERS:
        top = os.path.join(root, layer)
        for folder, dirs, files in os.walk(top):
            dirs[:] = [d for d in dirs if d != "tests"]  # a layer's tests may use anything
            for name in files:
                if name.endswith((".h", ".cpp")):
                    yield layer, os.path.join(folder, name)


def header_layers(root):
    """Header name -> the layer that holds it (a name in two layers: the lower one)."""
    where = {}
    for layer, path in sources(root):
        if path.endswith(".h"):
            name = os.path.basename(path)
            if name not in where or LAYERS.index(layer) < LAYERS.index(where[name]):
                where[name] = layer
    return where


def include_breaches(root):
    where = header_layers(root)
    for layer, path in sources(root):
        rel = os.path.relpath(path, root)
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
        client = rel.startswith(CALIBCTL + os.sep)
        own = {n for n in os.listdir(os.path.dirname(path)) if n.endswith(".h")}
        for inc in INCLUDE.findall(text):
            name = os.path.basename(inc)
            target = where.get(name)
            if target is None:
                continue  # a generated header or a system one in quotes
            if client:
                if name not in own and name not in CALIBCTL_MAY_INCLUDE and target != "protocol":
                    yield f"{rel}: calibctl includes {inc} ({target}/): it may include the protocol only"
            elif LAYERS.index(target) > LAYERS.index(layer):
                yield f"{rel}: includes {inc}, a header of {target}/, above {layer}/"


def json_breaches(root):
    for name in PUBLIC_PIPELINE:
        path = os.path.join(root, "pipeline", name)
        if not os.path.exists(path):
            continue
        with open(path, encoding="utf-8") as f:
            for n, line in enumerate(f, 1):
                code = line.split("//", 1)[0]
                if "nlohmann" in code or "json.hpp" in code:
                    yield f"pipeline/{name}:{n}: a public header of the pipeline names a JSON type"


def cmake_breaches(root):
    for folder in ("pipeline", CALIBCTL):
        path = os.path.join(root, folder, "CMakeLists.txt")
        if not os.path.exists(path):
            continue
        with open(path, encoding="utf-8") as f:
            for n, line in enumerate(f, 1):
                code = line.split("#", 1)[0]
                if SOURCE_IN_OTHER_FOLDER.search(code):
                    yield f"{folder}/CMakeLists.txt:{n}: compiles a source of another folder"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--root", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    root = os.path.abspath(ap.parse_args().root)
    breaches = list(include_breaches(root)) + list(json_breaches(root)) + list(cmake_breaches(root))
    for b in breaches:
        print(b)
    if breaches:
        print(f"{len(breaches)} layering breaches (core < drivers < pipeline < protocol < daemon)")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
