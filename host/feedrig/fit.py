"""Rigs from data: the keys of a rig file fitted to a measured step (issue 24).

:func:`fit_rig` runs the drive's step on the linked rig with the measured trace's gains and
amplitude, with the free keys changed through :mod:`feedrig.rig_overrides`, and finds the key
values whose simulated position best matches the measured one in the least-squares sense
(``scipy.optimize.least_squares``, trust-region reflective within bounds, on keys scaled by
their start values). The fit's statistics come from the Jacobian at the solution: the
residual variance ``s^2 = SSR / (n - p)``, the covariance ``s^2 (J^T J)^-1``, standard errors
and Student-t 95 % intervals, the correlation between keys. Keys that trade off (the trace
cannot tell them apart, e.g. the thrust constant and the mass of a rigid axis, which enter
only as their ratio) show as a correlation near +-1 or a near-singular ``J^T J``: the result
carries a warning naming them.

The model is the rig's; a fit can only be as right as the rig's structure (a rigid model
fitted to a flexible axis gives the mass that best explains the step, not the true one).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from feedrig.optim.space import Gains
from feedrig.rig import StepTest, Trace, open_rig, resolve_rig
from feedrig.rig_overrides import derived_rig, get_key, rig_document

__all__ = ["CORRELATION_LIMIT", "FitResult", "fit_rig"]

FloatArray = NDArray[np.float64]

#: |correlation| above which two fitted keys are reported as trading off
CORRELATION_LIMIT = 0.95
#: reciprocal condition number of J below which the fit is reported as not identifiable
RCOND_LIMIT = 1e-8


@dataclass
class FitResult:
    fitted: dict[str, float]
    start: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    std_error: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    correlation: list[list[float]]
    rms_start_m: float
    rms_fit_m: float
    samples: int
    evaluations: int
    success: bool
    message: str
    identifiable: bool
    warnings: list[str] = field(default_factory=list)
    rig_file: str | None = None
    base_rig: str = ""
    amplitude_m: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {"fitted": self.fitted, "start": self.start,
                "bounds": {k: list(v) for k, v in self.bounds.items()}, "std_error": self.std_error,
                "ci95": {k: list(v) for k, v in self.ci95.items()}, "correlation": self.correlation,
                "keys": list(self.fitted), "rms_start_m": self.rms_start_m, "rms_fit_m": self.rms_fit_m,
                "samples": self.samples, "evaluations": self.evaluations, "success": self.success,
                "message": self.message, "identifiable": self.identifiable, "warnings": self.warnings,
                "rig_file": self.rig_file, "base_rig": self.base_rig, "amplitude_m": self.amplitude_m}


def _bounds_for(key: str, start: float, given: Mapping[str, tuple[float, float]]) -> tuple[float, float]:
    if key in given:
        lo, hi = given[key]
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"bounds: {key}: LOW must be below HIGH, both finite (got {lo}:{hi})")
        if not lo <= start <= hi:
            raise ValueError(f"bounds: {key}: the rig's value {start:g} is outside {lo:g}:{hi:g}")
        return (float(lo), float(hi))
    if start == 0.0 or not math.isfinite(start):
        raise ValueError(f"bounds: {key}: the rig's value is {start:g}; give its range (--bounds {key}=LOW:HIGH)")
    a, b = start / 4.0, start * 4.0
    return (min(a, b), max(a, b))


def fit_rig(rig: str | Path, trace: Trace, gains: Gains | Mapping[str, float], free: Sequence[str], *,
            bounds: Mapping[str, tuple[float, float]] | None = None, amplitude_m: float | None = None,
            payload_kg: float | None = None, channel: str = "encoder_m", max_evaluations: int = 200,
            progress: Callable[[int, float], None] | None = None) -> FitResult:
    """Fit the rig file's keys ``free`` (dotted names) to ``trace``'s step response.

    The measured samples from the step start (t >= 0) are compared with the simulated
    ``channel`` interpolated onto their times; the step's amplitude is ``amplitude_m`` or the
    reference's final value less its first. Default bounds: a quarter to four times the rig's
    value. The calibrated rig file is :func:`feedrig.rig_overrides.derived_rig` of the result."""
    from scipy.optimize import least_squares
    from scipy.stats import t as student_t

    base = resolve_rig(rig)
    free = list(free)
    if not free:
        raise ValueError("free: name at least one rig-file key to fit")
    if len(set(free)) != len(free):
        raise ValueError(f"free: a key is given twice ({', '.join(free)})")
    doc = rig_document(base)
    start: dict[str, float] = {}
    for k in free:
        try:
            v = get_key(doc, k)
        except KeyError as e:
            raise ValueError(f"free: {e.args[0]} ({base.name}); fit keys the file sets") from None
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"free: {k}: is {v!r}, not a number")
        start[k] = float(v)
    given = dict(bounds or {})
    unknown = sorted(set(given) - set(free))
    if unknown:
        raise ValueError(f"bounds: {', '.join(unknown)} is not among the free keys ({', '.join(free)})")
    bnds = {k: _bounds_for(k, start[k], given) for k in free}
    if channel not in trace.channels:
        raise ValueError(f"trace: no {channel} channel (has {', '.join(trace.channels)})")
    t_all = trace.t_s
    sel = t_all >= 0.0
    t_m, y_m = t_all[sel], trace[channel][sel]
    if t_m.size < len(free) + 2:
        raise ValueError(f"trace: {t_m.size} samples from the step start, too few to fit {len(free)} keys")
    ref = trace["ref_m"]
    if amplitude_m is not None:
        amp = float(amplitude_m)
    else:  # as step_metrics reads it: from the reference's first value, or the position's when the
        # reference is at its final value from the first sample (a step at the first sample)
        amp = float(ref[-1] - (ref[0] if ref[0] != ref[-1] else trace[channel][0]))
    if amp == 0.0 or not math.isfinite(amp):
        raise ValueError("trace: the reference does not step (give --amplitude)")
    g = gains if isinstance(gains, Gains) else Gains.from_dict(gains)
    scale = np.array([abs(start[k]) if start[k] != 0.0 else max(abs(bnds[k][0]), abs(bnds[k][1])) for k in free])
    count = [0]

    def simulate(values: FloatArray) -> FloatArray:
        over = {k: float(v) for k, v in zip(free, values)}
        with open_rig(derived_rig(base, over), payload_kg=payload_kg) as r:
            r.set_gains(g)
            tick = r.tick_s
            sim = r.run(StepTest(amplitude_m=amp, duration_s=float(t_m[-1]) + tick))
        count[0] += 1
        if sim.faults:
            return np.full(t_m.shape, np.nan)
        return np.interp(t_m, sim.t_s, sim[channel])

    def residual(z: FloatArray) -> FloatArray:
        y = simulate(z * scale)
        r = (y - y_m) / abs(amp)
        r = np.where(np.isfinite(r), r, 10.0)  # a faulted candidate is far off, not a crash
        if progress is not None:
            progress(count[0], float(np.sqrt(np.mean(r * r))) * abs(amp))
        return r

    z0 = np.array([start[k] for k in free]) / scale
    lo = np.array([bnds[k][0] for k in free]) / scale
    hi = np.array([bnds[k][1] for k in free]) / scale
    r0 = residual(z0)
    sol = least_squares(residual, z0, bounds=(lo, hi), method="trf", x_scale=1.0, diff_step=1e-4,
                        max_nfev=max_evaluations, xtol=1e-10, ftol=1e-10, gtol=1e-10)
    values = sol.x * scale
    n, p = t_m.size, len(free)
    ssr = float(np.sum(sol.fun ** 2))
    s2 = ssr / max(n - p, 1)
    J = sol.jac * (1.0 / scale)[None, :] * abs(amp)  # d(position)/d(value) [m per key unit]
    sv = np.linalg.svd(J, compute_uv=False)
    rcond = float(sv[-1] / sv[0]) if sv.size and sv[0] > 0 else 0.0
    warnings: list[str] = []
    if rcond < RCOND_LIMIT:
        cov = np.full((p, p), np.nan)
    else:
        cov = s2 * (abs(amp) ** 2) * np.linalg.inv(J.T @ J)
    se = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    tq = float(student_t.ppf(0.975, max(n - p, 1)))
    identifiable = rcond >= RCOND_LIMIT
    for i in range(p):
        for j in range(i + 1, p):
            c = corr[i, j]
            if not np.isfinite(c) or abs(c) > CORRELATION_LIMIT:
                identifiable = False
                what = f"correlation {c:+.4f}" if np.isfinite(c) else "J^T J singular"
                warnings.append(f"{free[i]} and {free[j]} trade off ({what}): this trace cannot tell them apart; "
                                f"fix one of them (or fit to a test that separates them)")
    if rcond < RCOND_LIMIT and not warnings:
        warnings.append(f"the keys are not identifiable from this trace (reciprocal condition {rcond:.2e})")
    for k, v in zip(free, values):
        lo_k, hi_k = bnds[k]
        if math.isclose(v, lo_k, rel_tol=1e-6) or math.isclose(v, hi_k, rel_tol=1e-6):
            warnings.append(f"{k}: the fit ended at its bound ({v:g} of {lo_k:g}:{hi_k:g}); widen --bounds")
    fitted = {k: float(v) for k, v in zip(free, values)}
    out_rig = derived_rig(base, fitted)
    return FitResult(
        fitted=fitted, start=start, bounds=bnds,
        std_error={k: float(s) for k, s in zip(free, se)},
        ci95={k: (float(v - tq * s), float(v + tq * s)) for k, v, s in zip(free, values, se)},
        correlation=[[float(x) for x in row] for row in corr],
        rms_start_m=float(np.sqrt(np.mean(r0 ** 2))) * abs(amp), rms_fit_m=float(np.sqrt(ssr / n)) * abs(amp),
        samples=int(n), evaluations=count[0], success=bool(sol.success), message=str(sol.message),
        identifiable=identifiable, warnings=warnings, rig_file=str(out_rig), base_rig=str(base), amplitude_m=amp)
