"""The contract between the rig and a transport: the :class:`Link` protocol and its results.

A :class:`feedrig.rig.Rig` talks to the drive and the simulator only through these calls, so
the three links (``linked``, ``lcm``, ``can``) run the same test procedure. A refusal (a value or
command the drive turned down; nothing changed) comes back as a :class:`Refusal`, ``None`` when
accepted; a transport that failed raises :class:`feedrig.errors.LinkError`. A trace chunk comes
back as a :class:`TraceChunk` (samples and the CRC-32 as sent, ``None`` where nothing crossed a
wire). A link that can run a whole test in one call (the in-process link) also implements
:class:`WholeTestLink`; the rig probes for it with :func:`whole_test`.

This module imports nothing of feedrig but :mod:`feedrig.errors`' layer: links and rig both
build on it.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol, Sequence, TypedDict, runtime_checkable

import numpy as np
from numpy.typing import NDArray

__all__ = ["Refusal", "refusal", "TraceChunk", "TestOutcome", "RunResult", "Link", "WholeTestLink",
           "whole_test", "STATUS_KEYS"]

FloatArray = NDArray[np.float64]

#: the keys of every link's ``status()`` (the linked link's binding gives these names)
STATUS_KEYS: tuple[str, ...] = ("state", "faults", "first_fault", "limit_events", "limit_ticks", "tick",
                                "ticks_run", "moves_done", "missing_samples", "params_applied",
                                "params_refused", "trace_state")


class _RefusalBase(TypedDict):
    code: int  #: the firmware's FR_E_* code (negative)
    param: str  #: the field refused ("kv", "trace", "move.kind", ...)
    reason: str  #: the drive's text naming the field and its allowed range


class Refusal(_RefusalBase, total=False):
    """What the drive refused and why; nothing changed. ``transient``: the transfer itself failed
    (e.g. an SDO timeout on CAN), so the same request may be made again."""

    transient: bool


def refusal(code: int, param: str, reason: str, *, transient: bool = False) -> Refusal:
    """A :class:`Refusal` (``transient`` set only when True, as every link reports it)."""
    r = Refusal(code=int(code), param=str(param), reason=str(reason))
    if transient:
        r["transient"] = True
    return r


class TraceChunk(NamedTuple):
    """One window of one trace channel as the drive sent it."""

    samples: FloatArray
    crc32: int | None  #: CRC-32 of the little-endian doubles as sent; None: nothing crossed a wire


class TestOutcome(NamedTuple):
    """What the host reads after a whole test (the fields of those names in ``status()`` and
    ``trace_info()``)."""

    state: str  #: the trace state ("done" when the capture is whole, or frozen on a fault)
    n_samples: int
    first_tick: int
    trigger_tick: int
    pre_trigger: int
    decimation: int
    faults: list[str]
    first_fault: str | None
    limit_events: list[str]

    __test__ = False  # not a pytest class


class RunResult(NamedTuple):
    """The answer of :meth:`WholeTestLink.run_test`: the ticks run and either the refusal of the
    step that stopped it (outcome and rows None), or the outcome and the capture as rows
    (samples x channels)."""

    ticks_run: int
    refused: Refusal | None
    outcome: TestOutcome | None
    rows: FloatArray | None


class Link(Protocol):
    """What a Rig needs from a transport (every link implements all of it)."""

    name: str

    def rig_info(self) -> dict[str, Any]: ...
    def read_params(self) -> dict[str, float]: ...
    def write_params(self, values: Sequence[tuple[str, float]]) -> Refusal | None: ...
    def enable(self) -> Refusal | None: ...
    def disable(self) -> Refusal | None: ...
    def clear_faults(self) -> Refusal | None: ...
    def arm_trace(self, signals: Sequence[str], decimation: int, pre_trigger: int,
                  length: int) -> Refusal | None: ...
    def start_move(self, kind: str, amplitude_m: float, duration_s: float, frequency_hz: float = 0.0,
                   v_max_m_s: float = 0.0, a_max_m_s2: float = 0.0,
                   j_max_m_s3: float = 0.0) -> Refusal | None: ...
    def reset_plant(self, seed: int) -> None: ...
    def run_ticks(self, n: int, stop_on_fault: bool = True) -> int: ...
    def status(self) -> dict[str, Any]: ...
    def trace_info(self) -> dict[str, Any]: ...
    def read_trace(self, channel: int, first: int, count: int) -> TraceChunk | Refusal: ...
    def close(self) -> object: ...


class StorageLink(Link, Protocol):
    """A link whose drive stores parameters (the split links' drives)."""

    def store_params(self) -> Refusal | None: ...
    def restore_defaults(self) -> Refusal | None: ...


@runtime_checkable
class WholeTestLink(Protocol):
    """The fast path: :class:`feedrig.rig.Rig.run`'s steps and read-back in one call (the
    in-process link, where nothing crosses a wire)."""

    def run_test(self, signals: Sequence[str], decimation: int, pre_trigger: int, length: int, seed: int,
                 kind: str, amplitude_m: float, duration_s: float, frequency_hz: float, v_max_m_s: float,
                 a_max_m_s2: float, n_ticks: int, stop_on_fault: bool, j_max_m_s3: float) -> RunResult: ...


def whole_test(link: Link) -> WholeTestLink | None:
    """The link's whole-test call, or None (the split links: the rig takes the steps). A link may
    switch it off by setting ``run_test = None`` (a test's way to take the step-by-step path)."""
    return link if getattr(link, "run_test", None) is not None else None  # type: ignore[return-value]
