#!/usr/bin/env python3
"""The figures of docs/architecture.md: lines per folder, the longest
functions, the library dependency graph (from the CMake link lines).

Usage: scripts/architecture-figures.py [--top N]

A function is a definition that starts at column 0 (this code base's style:
namespace contents are not indented) and ends at the first later line that is
exactly "}"; its length counts both lines. Lambdas and member functions
defined inside a class body are part of their enclosing definition.
"""
import argparse
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LIBS = ["formats", "scenarios", "plant", "estimators", "tuners", "supervisor", "studies"]
OTHER = ["apps", "tests", "bench"]
SIG = re.compile(r"^[A-Za-z_][\w:<>,\s\*&~\[\]]*\b([\w:~]+)\s*\(")


def sources(folder):
    for dirpath, _, files in os.walk(os.path.join(ROOT, folder)):
        for f in sorted(files):
            if f.endswith((".h", ".cc")):
                yield os.path.join(dirpath, f)


def count_lines(folder):
    return sum(sum(1 for _ in open(p, encoding="utf-8", errors="replace")) for p in sources(folder))


def functions(path):
    lines = open(path, encoding="utf-8", errors="replace").read().split("\n")
    i = 0
    while i < len(lines):
        line = lines[i]
        m = SIG.match(line)
        if m and not line.startswith(("namespace", "struct", "class", "enum", "using", "template", "#", "//")):
            # The signature may span lines; the body opens on a line ending in "{".
            j = i
            while j < len(lines) and not lines[j].rstrip().endswith(("{", ";", "}")):
                j += 1
            if j < len(lines) and lines[j].rstrip().endswith("{"):
                k = j + 1
                while k < len(lines) and lines[k] != "}":
                    k += 1
                yield m.group(1), i + 1, k - i + 1
                i = k
        i += 1


def link_graph():
    edges = {}
    for lib in LIBS:
        text = open(os.path.join(ROOT, lib, "CMakeLists.txt")).read()
        deps = set(re.findall(r"hrsg::(\w+)", text)) - {lib}
        edges[lib] = sorted(deps, key=LIBS.index)
    return edges


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--top", type=int, default=12)
    a = ap.parse_args()
    total = sum(count_lines(f) for f in LIBS)
    print("| folder | lines | share of the libraries |\n|---|---:|---:|")
    for f in LIBS:
        n = count_lines(f)
        print(f"| `{f}/` | {n} | {100.0 * n / total:.0f} % |")
    for f in OTHER:
        print(f"| `{f}/` | {count_lines(f)} | - |")
    print(f"| libraries | {total} | 100 % |\n")
    rows = []
    for f in LIBS + ["apps"]:
        for p in sources(f):
            if p.endswith(".cc"):
                for name, line, n in functions(p):
                    rows.append((n, os.path.relpath(p, ROOT), line, name))
    rows.sort(reverse=True)
    print("| lines | function | where |\n|---:|---|---|")
    for n, p, line, name in rows[: a.top]:
        print(f"| {n} | `{name}` | `{p}:{line}` |")
    print()
    for lib, deps in link_graph().items():
        print(f"{lib} -> {', '.join(deps) if deps else '(none)'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
