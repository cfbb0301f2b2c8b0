#!/usr/bin/env python3
"""The closed loop on target equals the host's bit for bit.

Runs tests/target/closed_loop.c twice: built for the host (linked against the
host's firmware library) and cross-built for the Cortex-M (run in qemu by
firmware/target/qemu-run.sh), and requires the two outputs to be equal line for
line: the plant's discretisation, the libm-derived coefficients, every traced
double of the three Table 3 gain sets (as IEEE-754 bits), the trace read-out
CRCs and the final states. The host output is checked for its structure first,
so two empty or truncated outputs can never pass. Exit 0 equal, 1 not (with the
first difference decoded), 2 bad usage.

  compare_traces.py --host BUILD/tests/target/target_closed_loop_host \\
      --qemu-run firmware/target/qemu-run.sh --machine mps2-an500 --image BUILD/target/closed_loop.elf
"""
from __future__ import annotations

import argparse
import struct
import subprocess
import sys

N_SETS = 3
N_ROWS = 8000
N_CHANNELS = 8
SETS = ("non_optimized", "ga_control_model", "aga_rigid_flexible")


def as_double(hex_bits: str) -> float:
    return struct.unpack(">d", bytes.fromhex(hex_bits))[0]


def check_structure(lines: list[str]) -> str | None:
    """None when the host output has every record closed_loop.c promises."""
    expect = ["plant", "plant_bd"]
    for name in SETS:
        expect += [f"set {name}", "derived"] + [f"row {k}" for k in range(N_ROWS)] + ["crc", "end enabled 0 0 1"]
    expect.append(f"done {N_SETS}")
    if len(lines) != len(expect):
        return f"{len(lines)} lines, expected {len(expect)}"
    for i, (line, head) in enumerate(zip(lines, expect)):
        if not line.startswith(head + " ") and line != head:
            return f"line {i + 1}: {line[:60]!r} does not start with {head!r}"
        if head.startswith("row ") and len(line.split()) != 2 + N_CHANNELS:
            return f"line {i + 1}: {len(line.split()) - 2} channels, expected {N_CHANNELS}"
    return None


def first_difference(host: list[str], target: list[str]) -> str:
    for i, (h, t) in enumerate(zip(host, target)):
        if h == t:
            continue
        hf, tf = h.split(), t.split()
        where = f"line {i + 1} ({' '.join(hf[:2]) if hf[0] == 'row' else hf[0]})"
        for j, (a, b) in enumerate(zip(hf, tf)):
            if a != b:
                try:
                    ulps = abs(int(a, 16) - int(b, 16))
                    detail = f"field {j}: host {a} = {as_double(a)!r}, target {b} = {as_double(b)!r} ({ulps} ulp)"
                except ValueError:
                    detail = f"field {j}: host {a!r}, target {b!r}"
                hint = " (the coefficients derived with libm's exp differ: see docs/target.md)" if hf[0] == "derived" else ""
                return f"{where}, {detail}{hint}"
        return f"{where}: host {len(hf)} fields, target {len(tf)}"
    return f"host {len(host)} lines, target {len(target)} (the shorter one is a prefix of the other)"


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--host", required=True, help="the host build of closed_loop.c")
    ap.add_argument("--qemu-run", required=True, help="firmware/target/qemu-run.sh")
    ap.add_argument("--machine", required=True, help="qemu machine, e.g. mps2-an500")
    ap.add_argument("--image", required=True, help="the target build of closed_loop.c (.elf)")
    args = ap.parse_args(argv)

    host = subprocess.run([args.host], capture_output=True, text=True)
    target = subprocess.run([args.qemu_run, args.machine, args.image], capture_output=True, text=True)
    host_lines, target_lines = host.stdout.splitlines(), target.stdout.splitlines()
    ok = True
    if host.returncode != 0:
        print(f"host run failed (exit {host.returncode}): {host.stderr.strip()}", file=sys.stderr)
        ok = False
    if target.returncode != 0:
        print(f"target run failed (exit {target.returncode}): {target.stderr.strip()}", file=sys.stderr)
        ok = False
    problem = check_structure(host_lines)
    if problem is not None:
        print(f"host output malformed: {problem}", file=sys.stderr)
        return 1
    if host_lines != target_lines:
        n_diff = sum(h != t for h, t in zip(host_lines, target_lines)) + abs(len(host_lines) - len(target_lines))
        print(f"target differs from host in {n_diff} of {len(host_lines)} lines; first: "
              f"{first_difference(host_lines, target_lines)}", file=sys.stderr)
        return 1
    if not ok:
        return 1
    print(f"target ({args.machine}) equals host bit for bit: {N_SETS} Table 3 gain sets x {N_ROWS} ticks x "
          f"{N_CHANNELS} channels ({N_SETS * N_ROWS * N_CHANNELS} doubles), the plant, the derived "
          f"coefficients, the read-out CRCs and the final states")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
