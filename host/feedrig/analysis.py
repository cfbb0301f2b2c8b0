"""Trace-level analysis: the metrics of a recorded test, ready for JSON and tables."""

from __future__ import annotations

from typing import Any

import numpy as np

from feedrig.metrics import sine_metrics, step_metrics
from feedrig.rig import Trace

__all__ = ["step_report", "sine_report", "STEP_KEYS"]

#: the headline step metrics, in table order
STEP_KEYS = ("settling_time_s", "overshoot_pct", "rise_time_s", "iae", "iso", "fitness",
             "steady_state_error_m", "peak_current_a")


def _meta(trace: Trace) -> dict[str, Any]:
    m = trace.metadata
    return {"rig": m.get("rig"), "link": m.get("link"), "gains": m.get("gains"),
            "payload_kg": m.get("payload_kg"), "seed": m.get("seed"), "faults": list(trace.faults),
            "limit_events": m.get("limit_events", []), "versions": m.get("versions"),
            # the trace's sampling: decimation > 1 when a long test was recorded whole at a lower rate
            "sample_period_s": trace.sample_period_s,
            "decimation": int(round(trace.sample_period_s / trace.tick_s)) if trace.tick_s > 0.0 else 1}


def step_report(trace: Trace, amplitude_m: float | None = None) -> dict[str, Any]:
    """Step metrics on the encoder (the feedback) and on the interferometer."""
    t = trace.t_s
    ref = trace["ref_m"]
    faulted = bool(trace.faults)
    cur = trace.channels.get("i_meas_a")
    enc = step_metrics(t, ref, trace["encoder_m"], cur, step_start_s=0.0, amplitude_m=amplitude_m,
                       faulted=faulted)
    out: dict[str, Any] = {k: enc[k] for k in STEP_KEYS}
    # the times stay the fitness's (t_u is the test length when not settled, docs/tuning.md);
    # the flags say whether they were reached. A faulted run settled nowhere: its capture
    # ends at the fault tick, which is no settling time.
    out.update({"settling_time_5pct_s": enc["settling_time_5pct_s"], "settled": enc["settled"] and not faulted,
                "settled_5pct": enc["settled_5pct"] and not faulted, "rise_reached": enc["rise_reached"],
                "itae": enc["itae"],
                "fault_time_s": float(t[-1]) if faulted and len(t) else None})
    if "interferometer_m" in trace.channels:
        ifm = step_metrics(t, ref, trace["interferometer_m"], None, step_start_s=0.0,
                           amplitude_m=amplitude_m, faulted=faulted)
        out["interferometer"] = {k: ifm[k] for k in STEP_KEYS if k != "peak_current_a"}
        out["interferometer"].update(settled=ifm["settled"] and not faulted, rise_reached=ifm["rise_reached"])
    out.update(_meta(trace))
    return out


def sine_report(trace: Trace, frequency_hz: float) -> dict[str, Any]:
    t = trace.t_s
    out: dict[str, Any] = dict(sine_metrics(t, trace["ref_m"], trace["encoder_m"], frequency_hz))
    if "interferometer_m" in trace.channels:
        out["interferometer"] = dict(sine_metrics(t, trace["ref_m"], trace["interferometer_m"], frequency_hz))
    cur = trace.channels.get("i_meas_a")
    out["peak_current_a"] = float(np.max(np.abs(cur))) if cur is not None and len(cur) else None
    out.update(_meta(trace))
    return out
