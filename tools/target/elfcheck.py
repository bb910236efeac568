#!/usr/bin/env python3
"""Static checks on a Cortex-M ELF image (flexarm STM32F446 target and QEMU harness).

  elfcheck.py float ELF                 fail if a soft-float helper is linked
  elfcheck.py size ELF                  size report (flash, RAM, stack reserve)
  elfcheck.py image ELF                 vector table, initial SP, Thumb reset, flash bounds
  elfcheck.py stack ELF --root F ...    worst-case stack from the call graph (--limit BYTES)

Only the Python standard library and binutils (arm-none-eabi-objdump) are used; the
ELF32 little-endian structures are read directly.
"""
import argparse
import json
import re
import struct
import subprocess
import sys
from pathlib import Path

FLASH_BASE = 0x08000000
IMAGE_LIMIT = 0x08040000       # sectors 6 and 7 are parameter records (linker script)
SRAM_BASE = 0x20000000
SRAM_END = 0x20020000          # 128 KB

# Soft-float helpers: arithmetic, comparisons and every int<->float conversion
# (__aeabi_i2f and friends do not start with __aeabi_f/__aeabi_d but are float code too).
FLOAT_HELPER = re.compile(
    r"^(__aeabi_(f|d|[u]?[il]2[fd]|h2f|f2h)\w*"
    r"|__(add|sub|mul|div|neg|cmp|eq|ne|lt|le|gt|ge|unord|pow[id]|extend|trunc)[sdt]f\w*"
    r"|__(float|fix|fixuns)\w*[sdt]f\w*|__(float|fix)\w*)$")


class Elf:
    """Just enough ELF32-LE: sections, symbols, program headers, bytes at an address."""

    def __init__(self, path):
        self.path = path
        self.data = Path(path).read_bytes()
        d = self.data
        if d[:4] != b"\x7fELF" or d[4] != 1 or d[5] != 1:
            raise ValueError(f"{path}: not an ELF32 little-endian file")
        (self.e_type, self.e_machine, _, self.e_entry, e_phoff, e_shoff, _, _, e_phentsize,
         e_phnum, e_shentsize, e_shnum, e_shstrndx) = struct.unpack_from("<HHIIIIIHHHHHH", d, 16)
        self.sections = []
        for i in range(e_shnum):
            fields = struct.unpack_from("<IIIIIIIIII", d, e_shoff + i * e_shentsize)
            self.sections.append(dict(zip(
                ("name_off", "type", "flags", "addr", "offset", "size", "link", "info",
                 "align", "entsize"), fields)))
        shstr = self.sections[e_shstrndx]
        for s in self.sections:
            s["name"] = self._str(shstr["offset"] + s["name_off"])
        self.segments = []
        for i in range(e_phnum):
            fields = struct.unpack_from("<IIIIIIII", d, e_phoff + i * e_phentsize)
            self.segments.append(dict(zip(
                ("type", "offset", "vaddr", "paddr", "filesz", "memsz", "flags", "align"), fields)))
        self.symbols = {}
        for s in self.sections:
            if s["type"] == 2:  # SHT_SYMTAB
                strtab = self.sections[s["link"]]
                for j in range(s["size"] // 16):
                    name_off, value, size, info, _, shndx = struct.unpack_from(
                        "<IIIBBH", d, s["offset"] + 16 * j)
                    name = self._str(strtab["offset"] + name_off)
                    if name:
                        self.symbols.setdefault(name, (value, size, info & 0xF, shndx))

    def _str(self, off):
        end = self.data.index(b"\0", off)
        return self.data[off:end].decode()

    def section(self, name):
        for s in self.sections:
            if s["name"] == name:
                return s
        return None

    def read(self, addr, n):
        for s in self.sections:
            if s["type"] == 1 and s["addr"] <= addr and addr + n <= s["addr"] + s["size"]:
                off = s["offset"] + addr - s["addr"]
                return self.data[off:off + n]
        raise ValueError(f"address 0x{addr:08x} not in a loaded section")


def cmd_float(args):
    elf = Elf(args.elf)
    found = sorted(n for n, (_, _, typ, shndx) in elf.symbols.items()
                   if FLOAT_HELPER.match(n) and shndx != 0)
    if found:
        print(f"{args.elf}: soft-float helpers linked (the core must be integers only): "
              + ", ".join(found), file=sys.stderr)
        return 1
    print(f"{args.elf}: no soft-float helper linked")
    return 0


def image_usage(elf):
    flash = ram = 0
    for s in elf.sections:
        if not (s["flags"] & 2):  # SHF_ALLOC
            continue
        if s["name"] in (".stack_reserve",):
            continue
        if FLASH_BASE <= s["addr"] < SRAM_BASE and s["type"] == 1:
            flash += s["size"]
        elif s["addr"] >= SRAM_BASE:
            ram += s["size"]
            if s["type"] == 1:      # .data / .ramfunc also occupy flash (load image)
                flash += s["size"]
    stack = elf.section(".stack_reserve")
    return flash, ram, stack["size"] if stack else 0


def cmd_size(args):
    elf = Elf(args.elf)
    flash, ram, stack = image_usage(elf)
    rows = [(s["name"], s["addr"], s["size"]) for s in elf.sections
            if s["flags"] & 2 and s["size"]]
    print(f"size report: {args.elf}")
    for name, addr, size in rows:
        print(f"  {name:<16} 0x{addr:08x} {size:8d} bytes")
    print(f"  flash (image, sectors 0-5): {flash:7d} of {IMAGE_LIMIT - FLASH_BASE} bytes "
          f"({100.0 * flash / (IMAGE_LIMIT - FLASH_BASE):.1f} %)")
    print(f"  RAM (data+bss):             {ram:7d} of {SRAM_END - SRAM_BASE} bytes, "
          f"plus {stack} bytes reserved for the stack")
    return 0


def cmd_image(args):
    elf = Elf(args.elf)
    failures = []
    vt = elf.section(".isr_vector")
    if vt is None or vt["addr"] != FLASH_BASE:
        failures.append("vector table (.isr_vector) not at 0x08000000")
        vt_addr = FLASH_BASE
    else:
        vt_addr = vt["addr"]
    sp, reset = struct.unpack("<II", elf.read(vt_addr, 8))
    if not (SRAM_BASE < sp <= SRAM_END and sp % 8 == 0):
        failures.append(f"initial SP 0x{sp:08x} not 8-byte aligned inside SRAM")
    reset_sym = elf.symbols.get("Reset_Handler")
    if not reset & 1:
        failures.append(f"reset vector 0x{reset:08x} lacks the Thumb bit")
    if reset_sym is None or (reset & ~1) != (reset_sym[0] & ~1):
        failures.append("reset vector does not point at Reset_Handler")
    if elf.e_entry & ~1 != reset & ~1:
        failures.append("ELF entry differs from the reset vector")
    # every non-zero vector must be a Thumb address inside the image
    n_vec = vt["size"] // 4 if vt else 16
    vectors = struct.unpack(f"<{n_vec}I", elf.read(vt_addr, 4 * n_vec))
    for i, v in enumerate(vectors[1:], start=1):
        if v and (not v & 1 or not FLASH_BASE <= v < IMAGE_LIMIT):
            failures.append(f"vector {i} = 0x{v:08x} is not a Thumb address in the image")
    for seg in elf.segments:
        if seg["type"] != 1 or seg["filesz"] == 0:
            continue
        lo, hi = seg["paddr"], seg["paddr"] + seg["filesz"]
        if not (FLASH_BASE <= lo and hi <= IMAGE_LIMIT):
            failures.append(f"load segment 0x{lo:08x}..0x{hi:08x} outside flash sectors 0-5")
    for s in elf.sections:
        if s["flags"] & 2 and s["size"] and s["addr"] >= SRAM_BASE:
            if s["addr"] + s["size"] > SRAM_END:
                failures.append(f"section {s['name']} beyond SRAM")
    print(f"image checks: {args.elf}")
    print(f"  vector table 0x{vt_addr:08x}, {n_vec} entries; initial SP 0x{sp:08x}; "
          f"reset 0x{reset:08x} (Reset_Handler 0x{reset_sym[0] if reset_sym else 0:08x})")
    for f in failures:
        print(f"  FAIL: {f}", file=sys.stderr)
    if not failures:
        print("  ok: vector table at 0x08000000, SP in SRAM, Thumb reset handler, image in flash")
    return 1 if failures else 0


# ---------------------------------------------------------------- stack --------
INSN = re.compile(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$")
FUNC = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
REGLIST = re.compile(r"\{([^}]*)\}")


def reglist_count(text):
    m = REGLIST.search(text)
    if not m:
        return 0
    n = 0
    for part in m.group(1).split(","):
        part = part.strip()
        if "-" in part:
            a, b = part.split("-")
            n += int(b.strip()[1:]) - int(a.strip()[1:]) + 1
        elif part:
            n += 1
    return n


def disassemble(elf_path, objdump):
    """name -> {frame, calls:set, indirect:[addr], dynamic:bool} from the linked image."""
    out = subprocess.run([objdump, "-d", "--no-show-raw-insn", elf_path], check=True,
                         capture_output=True, text=True).stdout
    funcs, starts, cur = {}, {}, None
    for line in out.splitlines():
        m = FUNC.match(line)
        if m:
            cur = m.group(2)
            starts[int(m.group(1), 16)] = cur
            funcs[cur] = {"frame": 0, "calls": set(), "indirect": [], "dynamic": False,
                          "branches": []}
            continue
        m = INSN.match(line)
        if not m or cur is None:
            continue
        addr, op, rest = int(m.group(1), 16), m.group(2), m.group(3)
        f = funcs[cur]
        opb = op.split(".")[0]
        if opb == "push" or (opb == "stmdb" and rest.startswith("sp!")):
            f["frame"] += 4 * reglist_count(rest)
        elif opb == "vpush":
            regs = reglist_count(rest)
            f["frame"] += (8 if "d" in rest.split("{")[1][:2] else 4) * regs
        elif opb in ("sub", "subw") and re.match(r"sp,\s*(sp,\s*)?#", rest):
            f["frame"] += int(re.search(r"#(\d+)", rest).group(1))
        elif opb in ("sub", "subw") and rest.startswith("sp,"):
            f["dynamic"] = True          # sp adjusted by a register: alloca / VLA
        elif opb in ("str",) and re.match(r"\S+,\s*\[sp,\s*#-(\d+)\]!", rest):
            f["frame"] += int(re.search(r"#-(\d+)", rest).group(1))
        if opb in ("bl", "blx"):
            t = re.search(r"<([^>+]+)>", rest)
            if t:
                f["calls"].add(t.group(1))
            else:
                f["indirect"].append(addr)
        elif opb == "b" or op.startswith("b."):
            t = re.match(r"([0-9a-f]+)\s+<([^>]+)>", rest)
            if t:
                f["branches"].append((int(t.group(1), 16), t.group(2)))
        elif opb == "bx" and "lr" not in rest:
            f["indirect"].append(addr)
        elif (op.startswith("ldr") and rest.startswith("pc,") and "[sp" not in rest
              and not re.search(r"\[\w+,\s*\w+,\s*lsl #2\]", rest)) or \
                (opb == "mov" and rest.startswith("pc,")):
            # ldr pc, [sp], #4 is a return; ldr pc, [rT, rI, lsl #2] a switch jump table
            # inside the function (calls set LR: bl/blx; pointer tail calls are bx rN)
            f["indirect"].append(addr)
    # a branch to the first instruction of another function is a tail call
    for name, f in funcs.items():
        if name.startswith("__") and name.endswith("_veneer"):
            # linker long-branch stub (flash -> SRAM .ramfunc): ldr pc, [pc] to its target
            f["indirect"] = []
            f["calls"].add(name[2:-len("_veneer")])
        for target_addr, label in f["branches"]:
            callee = starts.get(target_addr)
            if callee and callee != name:
                f["calls"].add(callee)
    return funcs


def read_su(dirs):
    """function name -> static bytes, from -fstack-usage .su files (max over duplicates)."""
    su = {}
    for d in dirs:
        for p in Path(d).rglob("*.su"):
            for line in p.read_text().splitlines():
                parts = line.split("\t")
                if len(parts) >= 3:
                    name = parts[0].rsplit(":", 1)[-1]
                    su[name] = max(su.get(name, 0), int(parts[1]))
                    if parts[2].strip() not in ("static",):
                        su.setdefault("__dynamic__", set()).add(name)
    return su


def worst_stack(funcs, su, root, extra_edges):
    """(bytes, path) of the deepest chain from root; raises on recursion or unknowns."""
    memo = {}

    def frame(name):
        f = funcs.get(name)
        base = f["frame"] if f else 0
        return max(base, su.get(name, 0) if isinstance(su.get(name, 0), int) else 0)

    def visit(name, stack):
        if name in memo:
            return memo[name]
        if name in stack:
            raise ValueError("recursion: " + " -> ".join(stack + [name]))
        f = funcs.get(name)
        if f is None:
            raise ValueError(f"function {name} not found in the image")
        if f["dynamic"] or name in su.get("__dynamic__", set()):
            raise ValueError(f"{name} adjusts the stack dynamically (alloca/VLA)")
        callees = set(f["calls"]) | set(extra_edges.get(name, ()))
        if f["indirect"] and name not in extra_edges:
            sites = ", ".join(f"0x{a:08x}" for a in f["indirect"])
            raise ValueError(f"{name} makes indirect calls at {sites}; give their targets "
                             "with --indirect")
        best, best_path = 0, []
        for c in sorted(callees):
            b, p = visit(c, stack + [name])
            if b > best:
                best, best_path = b, p
        memo[name] = (frame(name) + best, [f"{name}({frame(name)})"] + best_path)
        return memo[name]

    return visit(root, [])


def cmd_stack(args):
    funcs = disassemble(args.elf, args.objdump)
    su = read_su(args.su_dir)
    extra = {}
    for spec in args.indirect:
        caller, targets = spec.split("=", 1)
        extra[caller] = [t for t in targets.split(",") if t]
    result = {"roots": {}, "limit": args.limit}
    failures = []
    total = 0
    for root in args.root:
        try:
            b, path = worst_stack(funcs, su, root, extra)
        except ValueError as e:
            failures.append(str(e))
            continue
        result["roots"][root] = {"bytes": b, "path": path}
        total += b
    # interrupts nest on top of thread mode: each level adds its handler's stack
    # plus the 8-word exception frame (+4 for alignment; no FPU context: soft-float).
    isr_total = 0
    for isr in args.isr:
        try:
            b, path = worst_stack(funcs, su, isr, extra)
        except ValueError as e:
            failures.append(str(e))
            continue
        result["roots"][isr] = {"bytes": b, "path": path, "isr": True}
        isr_total += b + 36
    result["worst_bytes"] = total + isr_total
    if args.json:
        print(json.dumps(result))
    else:
        for name, r in result["roots"].items():
            kind = "isr " if r.get("isr") else "root"
            print(f"  {kind} {name}: {r['bytes']} bytes via {' -> '.join(r['path'])}")
        print(f"  worst-case stack (thread + nested interrupts): {result['worst_bytes']} bytes "
              f"(limit {args.limit})")
    for f in failures:
        print(f"  FAIL: {f}", file=sys.stderr)
    if result["worst_bytes"] > args.limit:
        print(f"  FAIL: worst-case stack {result['worst_bytes']} > {args.limit} bytes",
              file=sys.stderr)
        return 1
    return 1 if failures else 0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    for name in ("float", "size", "image"):
        s = sub.add_parser(name)
        s.add_argument("elf")
    s = sub.add_parser("stack")
    s.add_argument("elf")
    s.add_argument("--root", action="append", required=True, help="thread-mode entry")
    s.add_argument("--isr", action="append", default=[], help="interrupt handler (nests)")
    s.add_argument("--su-dir", action="append", default=[], help="where the .su files are")
    s.add_argument("--indirect", action="append", default=[], help="CALLER=T1,T2 targets")
    s.add_argument("--limit", type=int, default=4096)
    s.add_argument("--objdump", default="arm-none-eabi-objdump")
    s.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    try:
        return {"float": cmd_float, "size": cmd_size, "image": cmd_image,
                "stack": cmd_stack}[args.cmd](args)
    except (OSError, ValueError, subprocess.CalledProcessError) as e:
        print(f"elfcheck: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
