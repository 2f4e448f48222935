#!/usr/bin/env python3
"""The import graph of one crate's top-level modules, and its cycles.

    scripts/imports.py harness/src      # one crate's source folder
    scripts/imports.py src --dot        # Graphviz instead of a list

Reads each module's files (`foo.rs`, `foo/*.rs`) for `crate::NAME` paths in
code (comments, doc links included, are left out: they name, they do not
use) and prints, per module, the modules it uses, then every pair of modules
that reach each other.
Exit status 1 when there is a cycle.
"""
import os
import re
import sys


def graph(src):
    mods = {}
    for dirpath, _, files in os.walk(src):
        for f in files:
            if not f.endswith(".rs"):
                continue
            rel = os.path.relpath(os.path.join(dirpath, f), src)
            top = rel.split(os.sep)[0]
            name = top[:-3] if top.endswith(".rs") else top
            if name in ("lib", "main"):
                continue
            with open(os.path.join(dirpath, f)) as fh:
                code = "\n".join(line.split("//")[0] for line in fh)
            deps = set(re.findall(r"crate::(\w+)", code))
            mods.setdefault(name, set()).update(d for d in deps if d != name)
    return {m: {d for d in ds if d in mods} for m, ds in mods.items()}


def reach(mods, a):
    seen, todo = set(), [a]
    while todo:
        for b in mods.get(todo.pop(), ()):
            if b not in seen:
                seen.add(b)
                todo.append(b)
    return seen


def main(argv):
    if len(argv) < 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    mods = graph(argv[1])
    cycles = sorted({tuple(sorted((a, b))) for a in mods for b in mods[a] if a in reach(mods, b)})
    if "--dot" in argv:
        print("digraph imports {")
        for m in sorted(mods):
            for d in sorted(mods[m]):
                print(f'  "{m}" -> "{d}";')
        print("}")
    else:
        for m in sorted(mods):
            print(f"{m} -> {', '.join(sorted(mods[m])) or '-'}")
        print(f"cycles: {', '.join(' <-> '.join(c) for c in cycles) or 'none'}")
    return 1 if cycles else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
