#!/usr/bin/env python3
"""`make check-layout`: the dependency rules of the layout (DESIGN.md "Layout"), checked.

- sim_plant imports flexarm_protocol, never the host package flexarm;
- flexarm_protocol imports neither flexarm nor sim_plant;
- firmware/core includes only its own headers and freestanding C headers (<stdint.h> ...);
- firmware/app includes no port header (the seam is firmware/hal/hal.h);
- host/flexarm has at most 10 modules at its top level, and every subpackage says in its
  __init__.py docstring what it is for.
Exit 1 with one line per violation; `--root DIR` checks another tree (the tests use it).
"""
import argparse
import ast
import re
import sys
from pathlib import Path

FREESTANDING = {"stdint.h", "stdbool.h", "stddef.h", "limits.h"}
MAX_TOP_MODULES = 10
INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]', re.M)


def imported_modules(path):
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.lineno, node.module


def forbidden_imports(pkg_dir, forbidden, root):
    for f in sorted(pkg_dir.rglob("*.py")):
        for line, mod in imported_modules(f):
            top = mod.split(".")[0]
            if top in forbidden:
                yield f"{f.relative_to(root)}:{line}: imports {mod} ({pkg_dir.name} must not import {top})"


def includes(c_dir):
    for f in sorted(list(c_dir.glob("*.c")) + list(c_dir.glob("*.h"))):
        for m in INCLUDE.finditer(f.read_text()):
            yield f, f.read_text().count("\n", 0, m.start()) + 1, m.group(1), m.group(2)


def check(root):
    root = Path(root)
    out = []
    if (root / "sim_plant").is_dir():
        out += forbidden_imports(root / "sim_plant", {"flexarm"}, root)
    proto = root / "protocol" / "flexarm_protocol"
    if proto.is_dir():
        out += forbidden_imports(proto, {"flexarm", "sim_plant"}, root)
    core = root / "firmware" / "core"
    if core.is_dir():
        own = {p.name for p in core.glob("*.h")}
        for f, line, kind, name in includes(core):
            if not (kind == '"' and name in own) and not (kind == "<" and name in FREESTANDING):
                shown = f"<{name}>" if kind == "<" else f'"{name}"'
                out.append(f"{f.relative_to(root)}:{line}: includes {shown} (the core includes only its own "
                           f"headers and {', '.join(sorted(FREESTANDING))})")
    app = root / "firmware" / "app"
    ports = root / "firmware" / "port"
    if app.is_dir() and ports.is_dir():
        port_headers = {p.name for p in ports.rglob("*.h")}
        for f, line, kind, name in includes(app):
            if "port/" in name or Path(name).name in port_headers:
                out.append(f"{f.relative_to(root)}:{line}: includes the port header {name} (the app sees only hal.h)")
    host = root / "host" / "flexarm"
    if host.is_dir():
        top = sorted(p.name for p in host.glob("*.py"))
        if len(top) > MAX_TOP_MODULES:
            out.append(f"host/flexarm: {len(top)} top-level modules (at most {MAX_TOP_MODULES}): {', '.join(top)}")
        for sub in sorted(p for p in host.iterdir() if p.is_dir() and p.name != "__pycache__"):
            init = sub / "__init__.py"
            doc = ast.get_docstring(ast.parse(init.read_text())) if init.exists() else None
            if not doc:
                out.append(f"host/flexarm/{sub.name}: no __init__.py docstring saying what it is for")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="check_layout", description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=Path(__file__).resolve().parents[1], type=Path)
    a = ap.parse_args(argv)
    problems = check(a.root)
    for p in problems:
        print(f"check-layout: {p}", file=sys.stderr)
    if not problems:
        print("check-layout: ok")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
