"""The CAN link's protocol tables, each read from its source where one exists.

- the firmware's result codes and their texts (``FR_E_*``, ``fr_strerror``) and its move kinds:
  from the firmware itself, through the native module (``_native.error_codes``,
  ``_native.move_kinds``);
- the SDO abort codes' texts: canopen's (:class:`canopen.SdoAbortedError`, CiA 301);
- the drive's EMCY codes and causes (``co_drive.h`` ``CO_EMCY_*``, ``co_cause_t``): the host's
  words for them, keyed by the firmware's numbers; ``tests/host/test_protocol_constants.py``
  fails when the header gains, loses or renumbers one.
"""

from __future__ import annotations

import math
import re
from typing import Any, Callable, Mapping, Sequence

from canopen import SdoAbortedError

from feedrig import _native

__all__ = [
    "ERROR_CODES", "STRERROR", "FR_OK", "FR_E_NAN", "FR_E_RANGE", "FR_E_INCONSISTENT", "FR_E_UNKNOWN",
    "FR_E_STATE", "FR_E_NOT_INTEGER", "FR_E_ARG", "FR_E_BUSY", "MOVE_KINDS", "EMCY_TEXTS", "CAUSES",
    "FAULT_NAMES", "fault_name", "LIMIT_NAMES", "STATES", "TRACE_STATES", "SIM_STATUS_TEXT", "INJECT",
    "MODE_TEST_MOVE", "MODE_CSP", "abort_text", "emcy_text", "transient_abort", "RANGE_ABORTS",
    "FILTER_PARAM", "num_text", "param_reason", "StatusSegments",
]

#: the firmware's result codes by name (fr_params.h), as the native module reports them
ERROR_CODES: dict[str, int] = {name: int(code) for name, (code, _text) in _native.error_codes().items()}
#: code -> fr_strerror's text
STRERROR: dict[int, str] = {int(code): str(text) for code, text in _native.error_codes().values()}
FR_OK = ERROR_CODES["FR_OK"]
FR_E_NAN = ERROR_CODES["FR_E_NAN"]
FR_E_RANGE = ERROR_CODES["FR_E_RANGE"]
FR_E_INCONSISTENT = ERROR_CODES["FR_E_INCONSISTENT"]
FR_E_UNKNOWN = ERROR_CODES["FR_E_UNKNOWN"]
FR_E_STATE = ERROR_CODES["FR_E_STATE"]
FR_E_NOT_INTEGER = ERROR_CODES["FR_E_NOT_INTEGER"]
FR_E_ARG = ERROR_CODES["FR_E_ARG"]
FR_E_BUSY = ERROR_CODES["FR_E_BUSY"]

#: move kind name -> the firmware's fr_move_kind_t (the 0x2200 sub 1 value)
MOVE_KINDS: dict[str, int] = {str(k): int(v) for k, v in _native.move_kinds().items()}

#: the drive's EMCY error codes (co_drive.h CO_EMCY_*) and what each means
EMCY_TEXTS: dict[int, str] = {
    0x0000: "error reset", 0x2310: "over-current", 0x6100: "non-finite value in the loops",
    0x8100: "communication: NMT left OPERATIONAL while enabled", 0x8120: "CAN error passive",
    0x8130: "heartbeat of the plant node lost", 0x8140: "recovered from bus-off",
    0x8200: "tick sequence: a sensor PDO lost, late or stale", 0x8210: "malformed PDO (length or format)",
    0x8240: "unexpected SYNC length", 0x8250: "sensor samples missing (watchdog)",
    0x8500: "diverged: the loop left every physical bound", 0x8611: "following error", 0x8612: "travel limit",
    0x7305: "feedback lost: no sensor sample within the feedback time-out (incremental sensor 1 fault)",
}
#: why the drive's port raised a fault or an EMCY (co_drive.h co_cause_t: EMCY byte 4, 0x2401 sub 16)
CAUSES: dict[int, str] = {
    0: "", 1: "lost sensor PDO", 2: "stale sensor PDO", 3: "malformed frame", 4: "bus-off",
    5: "plant heartbeat timeout", 6: "error passive", 7: "plant stalled in a run",
    8: "NMT left OPERATIONAL", 9: "drive fault", 10: "no sensor PDO within the feedback time-out"}
#: fault bit number -> name (fr_fault_name); a bit not named here reads as fault_bit_N
FAULT_NAMES: dict[int, str] = {0: "overcurrent", 1: "following_error", 2: "travel_limit", 3: "nonfinite",
                               4: "watchdog", 5: "tick_sequence", 6: "external", 7: "diverged",
                               9: "feedback_lost"}


def fault_name(bit: int) -> str:
    return FAULT_NAMES.get(bit, f"fault_bit_{bit}")


LIMIT_NAMES = ["speed", "current", "voltage", "duty"]
STATES = ["disabled", "enabled", "running", "fault"]
TRACE_STATES = ["idle", "armed", "triggered", "done"]
SIM_STATUS_TEXT = {0: "ok", 1: "refused", 2: "no actuation PDO from the drive in time",
                   3: "an actuation PDO for a later tick or another epoch", 4: "stopped: the drive faulted",
                   5: "stopped by STOP",
                   6: "a tick missed its deadline (a late actuation, or a late SYNC from the master; "
                      "--miss-policy fault)",
                   7: "no SYNC from the master within the tick timeout (--sync external)"}
INJECT = {"clear": 0, "drop_sensor": 1, "stale_sensor": 2, "malformed": 3, "drop_actuation": 4,
          "duplicate": 5, "classic": 6, "drop_segment": 7, "delay": 8}
MODE_TEST_MOVE = -16
MODE_CSP = 8


def abort_text(code: int) -> str:
    """``SDO abort 0xCODE (text)``, the text canopen has for the CiA 301 code."""
    return f"SDO abort 0x{code:08X} ({SdoAbortedError.CODES.get(code, 'unknown abort code')})"


def emcy_text(code: int, cause: int = 0) -> str:
    t = f"EMCY 0x{code:04X} {EMCY_TEXTS.get(code, 'manufacturer-specific')}"
    c = CAUSES.get(cause, "")
    return t + (f" ({c})" if c and c not in t else "")


def transient_abort(code: int) -> bool:
    """An SDO abort of the transfer itself (CiA 301 classes 0x0503 toggle and 0x0504 protocol:
    timed out, command, block size, sequence number, CRC): the transport failed, not the
    request, so the same request may well succeed again (the Rig re-requests the chunk)."""
    return (int(code) & 0xFFFF0000) in (0x05030000, 0x05040000)


#: SDO aborts that mean the trace window itself cannot be read (outside the capture, or no
#: finished capture): the only ones that say "the capture must hold the window".
RANGE_ABORTS = {0x06090030: FR_E_RANGE, 0x08000022: FR_E_STATE}

#: a setpoint / feedback filter's parameter (docs/filters.md): its filter and its field
FILTER_PARAM = re.compile(r"([iv]_filt\d+)_(type|f_hz|zeta|width_hz|depth_db)")


def num_text(v: float) -> str:
    """A value in a refusal's text (the drive's format: 10 significant digits, inf / -inf)."""
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.10g}"


def param_reason(params: Mapping[str, Mapping[str, Any]], code: int, name: str, value: float,
                 staged: Sequence[tuple[str, float]], read: Callable[[str], float]) -> str:
    """The drive's reason for refusing parameter ``name`` = ``value`` with ``code``, as every
    link gives it (firmware/port/common/drive_service.cpp): the field, the firmware's text and the
    allowed range. ``params``: the native parameter table by name; ``staged``: the refused
    transaction's values; ``read``: the drive's running value of a parameter."""
    d = params.get(name)
    reason = f"{name}: {STRERROR.get(code, 'unknown error')}"
    band = filter_band_reason(code, name, staged, read) if d is not None else None
    if band is not None:
        reason = band
    elif d is not None and code in (FR_E_RANGE, FR_E_NAN, FR_E_NOT_INTEGER):
        reason += (f" (allowed {d['range']}{', integer' if d['integer'] else ''} {d['unit']}, got "
                   f"{num_text(value)})")
    elif code == FR_E_INCONSISTENT and name == "travel_max_m":
        reason += " (travel_min_m must be below travel_max_m)"
    elif code == FR_E_INCONSISTENT:
        reason += " (a back-calculation tracking time must be at least its loop period)"
    elif code == FR_E_STATE:
        reason += " (may change only while the axis is disabled)"
    return reason


def filter_band_reason(code: int, name: str, staged: Sequence[tuple[str, float]],
                       read: Callable[[str], float]) -> str | None:
    """The drive's reason for a filter frequency or notch width outside its loop's band
    (FR_E_INCONSISTENT; firmware/port/common/drive_service.cpp filter_refusal, the same text):
    the set refused is the drive's running one with the transaction's values over it."""
    m = FILTER_PARAM.fullmatch(name)
    if code != FR_E_INCONSISTENT or m is None or m.group(2) not in ("f_hz", "width_hz"):
        return None
    vals = dict(staged)

    def p(n: str) -> float:
        return float(vals[n]) if n in vals else read(n)

    max_hz = 0.9 * 0.5 / (p("tick_s") * p("speed_div"))
    head = f"{name}: {STRERROR[FR_E_INCONSISTENT]} (allowed (0, "
    tail = ", below 0.45 / the speed loop's period tick_s x speed_div"
    pre = m.group(1)
    if m.group(2) == "f_hz":
        return f"{head}{num_text(max_hz)}) Hz{tail}, got {num_text(p(pre + '_f_hz'))})"
    f = p(pre + "_f_hz")
    w = 2.0 * min(f, max_hz - f)
    return (f"{head}{num_text(w)}) Hz, the notch's band f_hz -+ width_hz/2 inside (0, {num_text(max_hz)}) Hz{tail}, "
            f"got {num_text(p(pre + '_width_hz'))})")


class StatusSegments:
    """Classic mode: SIM_STATUS from its seven 8-byte segments (feedrig-classic.dbc), in order;
    the payload, once whole, is decoded as the FD frame (feedrig.dbc). A segment out of order,
    with other tick bits or of another length drops the payload so far."""

    def __init__(self, db: Any, db_classic: Any) -> None:
        self._db, self._classic = db, db_classic
        self._segs: list[bytes] = []
        self._bits = -1

    def feed(self, data: bytes) -> dict[str, Any] | None:
        """One segment; the decoded SIM_STATUS when it was the last one of a whole payload."""
        try:
            if len(data) != 8:
                raise ValueError("not an 8-byte segment")
            seg = self._classic.decode_message("SIM_STATUS_SEG", data, decode_choices=False)
        except Exception:  # noqa: BLE001
            self._segs = []
            return None
        index, bits = int(seg["seg_index"]), int(seg["seg_tick"])
        if index == 0:
            self._segs, self._bits = [], bits
        elif index != len(self._segs) or bits != self._bits:
            self._segs = []
            return None
        self._segs.append(int(seg[f"bytes_{index}"]).to_bytes(7, "little"))
        msg = self._db.get_message_by_name("SIM_STATUS")
        if len(self._segs) * 7 < msg.length:
            return None
        whole = b"".join(self._segs)
        payload = whole[: msg.length]
        self._segs = []
        if any(whole[msg.length:]) or int.from_bytes(payload[:4], "little") & 31 != bits:
            return None
        try:
            return dict(msg.decode(payload, decode_choices=False))
        except Exception:  # noqa: BLE001
            return None
