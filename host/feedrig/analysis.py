"""Trace-level analysis: the metrics of a recorded test, ready for JSON and tables.

The reports live in :mod:`feedrig.metrics` beside the metrics they are made of (so that
``metrics.step_metrics(trace)`` needs no module above it); this module keeps their
import path for the commands."""

from __future__ import annotations

from feedrig.metrics import STEP_KEYS, sine_report, step_report

__all__ = ["step_report", "sine_report", "STEP_KEYS"]
