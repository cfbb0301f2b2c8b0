#!/usr/bin/env python3
"""Size of the firmware core on the Cortex-M target, against its budget.

Reads what the target build (build/target) wrote in target-build.txt: the core's
objects (per module .text/.data/.bss, from arm-none-eabi-size), the footprint
program (the whole core API as a drive links it, with newlib's libm/libc),
the RAM probe (sizeof fr_axis_t and its trace buffer on the target ABI) and the
call graphs with stack frames (-fcallgraph-info=su) for the tick's stack. Prints
one `name ... value` line each (scripts/bench.sh collects them); with --check,
exits 1 naming every figure over its budget in size-budget.txt.

  firmware/target/size_report.py build/target [--check]
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def read_kv(path: Path) -> dict[str, str]:
    out: dict[str, str] = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            key, _, value = line.partition(" ")
            out[key] = value.strip()
    return out


def berkeley_sizes(size_tool: str, files: list[str]) -> list[tuple[int, int, int]]:
    out = subprocess.run([size_tool, "-B", *files], capture_output=True, text=True, check=True).stdout
    rows = [line.split() for line in out.splitlines()[1:] if line.strip()]
    return [(int(r[0]), int(r[1]), int(r[2])) for r in rows]


def symbol_sizes(nm_tool: str, obj: str) -> dict[str, int]:
    out = subprocess.run([nm_tool, "-S", obj], capture_output=True, text=True, check=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4:
            sizes[parts[3]] = int(parts[1], 16)
    return sizes


NODE = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"')
EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
FRAME = re.compile(r"\\n(\d+) bytes \((static|dynamic[^)]*)\)")


def tick_stack(objects: list[str], root: str = "fr_axis_step") -> tuple[int, list[str], list[str]]:
    """Worst-case stack of `root` over the core's call graphs: (bytes, the deepest path,
    the functions outside the core it may call, whose frames are not known here)."""
    frames: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    for obj in objects:
        ci = Path(obj.removesuffix(".obj") + ".ci")  # gcc's auxiliary name: x.c.obj -> x.c.ci
        if not ci.is_file():
            raise SystemExit(f"size_report: no call graph {ci.name} beside {Path(obj).name} "
                             "(the core must be compiled with -fcallgraph-info=su, not through a compiler cache)")
        text = ci.read_text()
        for title, label in NODE.findall(text):
            m = FRAME.search(label)
            if m:
                if m.group(2) != "static":
                    raise SystemExit(f"size_report: {title} has a {m.group(2)} stack frame: no bound")
                frames[title] = int(m.group(1))
        for src, dst in EDGE.findall(text):
            calls.setdefault(src, set()).add(dst)
    external: set[str] = set()
    memo: dict[str, tuple[int, list[str]]] = {}

    def worst(f: str, seen: frozenset[str]) -> tuple[int, list[str]]:
        if f in seen:
            raise SystemExit(f"size_report: recursion through {f}: the stack has no bound")
        if f not in frames:
            external.add(f.split(":")[-1])
            return 0, []
        if f not in memo:
            best: tuple[int, list[str]] = (0, [])
            for g in sorted(calls.get(f, ())):
                best = max(best, worst(g, seen | {f}), key=lambda t: t[0])
            memo[f] = (frames[f] + best[0], [f.split(":")[-1]] + best[1])
        return memo[f]

    total, path = worst(root, frozenset())
    return total, path, sorted(external)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("target_build", type=Path, help="the target build folder (build/target)")
    ap.add_argument("--budget", type=Path, default=HERE / "size-budget.txt")
    ap.add_argument("--check", action="store_true", help="exit 1 when a figure is over its budget")
    args = ap.parse_args(argv)
    info_file = args.target_build / "target-build.txt"
    if not info_file.is_file():
        print(f"size_report: {info_file} not found (build the target: cmake --build build)", file=sys.stderr)
        return 2
    info = read_kv(info_file)
    budget = {k: int(v.split()[0]) for k, v in read_kv(args.budget).items()}
    objects = [o for o in info["core_objects"].split(";") if o]
    cpu = info["cpu_flags"].replace("-mthumb", "").strip()
    figures: dict[str, int] = {}
    lines: list[str] = []

    sizes = berkeley_sizes(info["size"], objects)
    for obj, (text, data, bss) in sorted(zip(objects, sizes), key=lambda t: os.path.basename(t[0])):
        module = os.path.basename(obj).removesuffix(".obj")
        lines.append(f"target_size_bytes {module} text {text} data {data} bss {bss}")
    text = sum(s[0] for s in sizes)
    static_ram = sum(s[1] + s[2] for s in sizes)
    figures["core_text"], figures["core_static_ram"] = text, static_ram
    lines.append(f"target_size_bytes total text {text} data {sum(s[1] for s in sizes)} bss "
                 f"{sum(s[2] for s in sizes)} ({len(objects)} modules; {cpu} -O2, gcc {info['compiler_version']}; "
                 f"budget text <= {budget['core_text']}, data + bss <= {budget['core_static_ram']})")

    (ftext, fdata, fbss), = berkeley_sizes(info["size"], [info["footprint"]])
    figures["linked_flash"] = ftext + fdata
    lines.append(f"target_linked_bytes flash {ftext + fdata} ram {fdata + fbss} (text {ftext} data {fdata} "
                 f"bss {fbss}: every core function with the newlib libm/libc it calls, vectors and start-up; "
                 f"budget flash <= {budget['linked_flash']})")

    probe = symbol_sizes(info["nm"], info["ram_probe"])
    trace = probe["fr_ram_trace_buffer_bytes"]
    state = probe["fr_ram_axis_bytes"] - trace
    figures["axis_state"], figures["trace_buffer"] = state, trace
    lines.append(f"target_axis_state_bytes {state} (sizeof(fr_axis_t) without the trace buffer, owned by "
                 f"the caller; budget <= {budget['axis_state']})")
    lines.append(f"target_trace_buffer_bytes {trace} (FR_TRACE_CAPACITY = {trace // 8} doubles in fr_axis_t; "
                 f"budget <= {budget['trace_buffer']})")

    stack, path, external = tick_stack(objects)
    figures["tick_stack"] = stack
    lines.append(f"target_tick_stack_bytes {stack} (worst case of fr_axis_step in the core: "
                 f"{' > '.join(path)}; plus a libm/libc leaf: {', '.join(external)}; "
                 f"budget <= {budget['tick_stack']})")
    print("\n".join(lines))

    if args.check:
        over = [f"{k} {v} > {budget[k]}" for k, v in figures.items() if v > budget[k]]
        missing = sorted(set(budget) - set(figures))
        if missing:
            print(f"size_report: budget entries without a figure: {', '.join(missing)}", file=sys.stderr)
            return 1
        if over:
            print(f"size_report: over budget ({args.budget.name}): {'; '.join(over)}", file=sys.stderr)
            return 1
        print(f"size_report: within budget ({len(figures)} figures, {args.budget.name})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
