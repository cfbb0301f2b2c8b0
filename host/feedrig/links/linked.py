"""The in-process link: the firmware core and the plant in this process (``_native.LinkedRig``).

:class:`LinkedLink` implements :class:`feedrig.links.base.Link` and the whole-test fast path
(:class:`~feedrig.links.base.WholeTestLink`): one native call runs a test's steps and hands
back its outcome and the whole capture. Every call it offers is named here; nothing else of the
native object is reachable through it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from feedrig import _native
from feedrig.errors import rig_file_error
from feedrig.links.base import Refusal, RunResult, TestOutcome, TraceChunk

__all__ = ["LinkedLink"]


class LinkedLink:
    """The in-process link: firmware core and plant in this process."""

    name = "linked"

    def __init__(self, rig_path: Path, payload_kg: float | None, seed: int) -> None:
        try:
            self._r = r = _native.LinkedRig(str(rig_path), payload_kg, seed)
        except (_native.RigFileError, RuntimeError) as e:  # or a value that fails once the mechanics are assembled
            raise rig_file_error(rig_path, e) from None
        # the calls of a step-by-step run bound once (no Python frame of ours per call); their
        # refusals are the binding's dicts of the Refusal keys
        self.disable, self.enable, self.clear_faults = r.disable, r.enable, r.clear_faults
        self.reset_plant, self.arm_trace, self.start_move = r.reset_plant, r.arm_trace, r.start_move
        self.run_ticks, self.status, self.trace_info = r.run_ticks, r.status, r.trace_info
        self.read_params, self.write_params, self.rig_info = r.read_params, r.write_params, r.rig_info
        self._run_test = r.run_test

    def run_test(self, signals: Sequence[str], decimation: int, pre_trigger: int, length: int, seed: int,
                 kind: str, amplitude_m: float, duration_s: float, frequency_hz: float, v_max_m_s: float,
                 a_max_m_s2: float, n_ticks: int, stop_on_fault: bool, j_max_m_s3: float = 0.0) -> RunResult:
        """Rig.run's steps and read-back in one native call (the move's fields positional: keyword
        parsing is a measurable part of a linked run)."""
        ran, refused, outcome, rows = self._run_test(signals, decimation, pre_trigger, length, seed, kind,
                                                     amplitude_m, duration_s, frequency_hz, v_max_m_s,
                                                     a_max_m_s2, n_ticks, stop_on_fault, j_max_m_s3)
        return RunResult(ran, refused, None if outcome is None else TestOutcome._make(outcome), rows)

    def read_trace(self, channel: int, first: int, count: int) -> TraceChunk | Refusal:
        r = self._r.read_trace(channel, first, count, False)
        return r if isinstance(r, dict) else TraceChunk(*r)  # type: ignore[return-value]

    def read_trace_all(self) -> Any:
        """The whole capture as rows (samples x channels), in one copy."""
        return self._r.read_trace_all()

    def set_external_force_n(self, force_n: float) -> None:
        """A constant external force on the carriage from the next tick [N]."""
        self._r.set_external_force_n(force_n)

    def plant_state(self) -> Any:
        """The plant's state vector (the binding's shape)."""
        return self._r.plant_state()

    def modes(self) -> Any:
        """The rig's modes as the linked plant assembled them."""
        return self._r.modes()

    def close(self) -> None:
        pass
