"""What every recording reader returns (:mod:`feedrig.replay` for LCM event logs,
:mod:`feedrig.can_replay` for ``candump -L`` logs): a run and the error for a recording that
cannot be read back whole."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from feedrig.rig import Trace

__all__ = ["ReplayError", "RecordedRun"]


class ReplayError(ValueError):
    """A recording that cannot be read back whole (exit 2: bad input)."""


@dataclass
class RecordedRun:
    """One run of a recording: its trace and what the log says about it. ``prefix``: where in
    the recording it ran (the LCM channel prefix; on CAN the interface and drive node);
    ``events``: the recording's events (LCM messages, CAN frames)."""

    trace: Trace
    prefix: str
    test: dict[str, Any]
    events: int = 0
    params: dict[str, float] = field(default_factory=dict)
