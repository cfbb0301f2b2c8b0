"""The host's protocol constants against their sources: each fails when a copy drifts.

The host reads the firmware's result codes, their texts and the move kinds through the native
module, the LCM command numbers from the generated LCM bindings, and the SDO abort texts from
canopen; what it still keeps (the words for the drive's EMCY codes and causes, the STOP reply
code) is held here to the C headers that define the numbers.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from canopen import SdoAbortedError

from feedrig import _native
from feedrig.links import can_link, can_protocol, lcm_link

ROOT = Path(__file__).resolve().parents[2]


def _c_enum(path: Path, prefix: str) -> dict[str, int]:
    """NAME = value pairs of ``prefix``* enumerators (explicit values) in a C header."""
    text = path.read_text()
    return {m.group(1): int(m.group(2), 0) for m in re.finditer(rf"\b({prefix}\w*)\s*=\s*(-?(?:0x)?[0-9A-Fa-f]+)\b",
                                                                text)}


def _c_defines(path: Path, prefix: str) -> dict[str, int]:
    text = path.read_text()
    return {m.group(1): int(m.group(2), 16) for m in re.finditer(rf"#define\s+({prefix}\w*)\s+0x([0-9A-Fa-f]+)u?\b",
                                                                 text)}


def test_error_codes_are_the_firmware_header_s() -> None:
    header = _c_enum(ROOT / "firmware/include/feedrig/fr_params.h", "FR_(?:OK|E_)")
    assert header and {**header} == can_protocol.ERROR_CODES
    assert can_link.FR_E_RANGE == header["FR_E_RANGE"] and can_link.FR_E_STATE == header["FR_E_STATE"]


def test_strerror_texts_are_fr_strerror_s() -> None:
    src = (ROOT / "firmware/src/fr_params.c").read_text()
    body = src[src.index("const char *fr_strerror"):]
    body = body[: body.index("\n}\n")]
    header = _c_enum(ROOT / "firmware/include/feedrig/fr_params.h", "FR_(?:OK|E_)")
    texts = {header[m.group(1)]: m.group(2) for m in re.finditer(r'case (FR_\w+): return "([^"]*)";', body)}
    assert texts == can_protocol.STRERROR
    assert _native.strerror(12345) == "unknown error"


def test_move_kinds_agree_firmware_lcm_and_can() -> None:
    header = _c_enum(ROOT / "firmware/include/feedrig/fr_refgen.h", "FR_MOVE_")
    firmware = {k[len("FR_MOVE_"):].lower(): v for k, v in header.items()}
    assert firmware == can_protocol.MOVE_KINDS == dict(_native.move_kinds())
    lcm_types = lcm_link.load_types()
    assert lcm_link.move_kinds(lcm_types) == firmware


def _lcm_consts(name: str) -> dict[str, int]:
    text = (ROOT / "lcm_types" / f"{name}.lcm").read_text()
    out: dict[str, int] = {}
    for decl in re.findall(r"const\s+\w+\s+([^;]+);", text):
        for part in decl.split(","):
            k, v = part.split("=")
            out[k.strip()] = int(v.strip())
    return out


@pytest.mark.parametrize("name", ["lcmt_drive_command", "lcmt_sim_control", "lcmt_sim_reply", "lcmt_test_move",
                                  "lcmt_drive_ack", "lcmt_drive_status"])
def test_lcm_constants_are_the_lcm_files(name: str) -> None:
    """The generated bindings (which the LCM link uses) carry each .lcm file's constants."""
    consts = _lcm_consts(name)
    assert consts
    gen = getattr(lcm_link.load_types(), name)
    assert {k: getattr(gen, k) for k in consts} == consts


def test_lcm_link_takes_no_command_number_of_its_own() -> None:
    """No `_ENABLE, _DISABLE, ... = 1, 2, ...` copy: the link's commands are the bindings' names."""
    src = Path(lcm_link.__file__).read_text()
    assert not re.search(r"^_?[A-Z_]+(, _?[A-Z_]+)+ = \d", src, re.M)
    assert "_MOVE_KINDS" not in src and "_MOVE_KINDS" not in Path(can_link.__file__).read_text()


def test_code_stopped_is_the_lcm_port_s() -> None:
    m = re.search(r"kCodeStopped = (-?\d+);", (ROOT / "transport/lcm/lcm_port.hpp").read_text())
    assert m and int(m.group(1)) == lcm_link.CODE_STOPPED


def test_emcy_codes_and_causes_are_the_drive_s() -> None:
    header = ROOT / "firmware/port/canopen/co_drive.h"
    emcy = _c_defines(header, "CO_EMCY_")
    assert emcy and set(emcy.values()) == set(can_protocol.EMCY_TEXTS)
    causes = _c_enum(header, "CO_CAUSE_")
    assert causes and set(causes.values()) == set(can_protocol.CAUSES)


def test_sdo_abort_texts_are_canopen_s() -> None:
    aborts = _c_defines(ROOT / "firmware/port/canopen/co_drive.h", "CO_ABORT_")
    assert aborts
    for code in aborts.values():  # every abort the drive sends has its CiA 301 text
        assert code in SdoAbortedError.CODES, hex(code)
        assert can_protocol.abort_text(code) == f"SDO abort 0x{code:08X} ({SdoAbortedError.CODES[code]})"
    assert can_protocol.abort_text(0x12345678) == "SDO abort 0x12345678 (unknown abort code)"
