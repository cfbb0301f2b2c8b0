"""feedrig: rehearsal rig and tuner for linear-motor feed axes.

    import feedrig
    with feedrig.open_rig("paper-flexible") as rig:
        rig.set_gains(feedrig.Gains(13.453, 0.005133, 261.67, 0.0012, 208.333))
        trace = rig.run(feedrig.StepTest(amplitude_m=0.1, duration_s=0.1))
        print(feedrig.metrics.step_metrics(trace))
"""
from __future__ import annotations

from feedrig.version import __version__

import logging as _logging

# the library's diagnostics (retries, SDO resyncs, process starts and stops) go to the "feedrig"
# logger hierarchy; an application decides where they go (nothing is printed unless it does)
_logging.getLogger("feedrig").addHandler(_logging.NullHandler())

from feedrig import frf, metrics
from feedrig.gains import PAPER_TABLE3, Gains
from feedrig.rig import (
    DriveError,
    FeedrigError,
    LinkError,
    ParamRefused,
    Rig,
    RigFileError,
    SCurveTest,
    SineTest,
    StepTest,
    Trace,
    TraceError,
    TrapezoidTest,
    list_rigs,
    open_rig,
)

__all__ = [
    "__version__", "frf", "metrics", "Gains", "PAPER_TABLE3", "DriveError", "FeedrigError", "LinkError",
    "ParamRefused", "Rig", "RigFileError", "SCurveTest", "SineTest", "StepTest", "Trace", "TraceError",
    "TrapezoidTest", "list_rigs", "open_rig",
]
