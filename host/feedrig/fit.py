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

A measured frequency response (:class:`FrfData`, the CSV ``feedrig frf --csv-out`` writes) is
fitted as well as, or instead of, a step: its residual at each measured frequency is the complex
log ratio ``log(H_rig / H_measured)``, as two real numbers (the log-magnitude difference in nepers
and the phase difference in radians, wrapped to (-pi, pi]); ``H_rig`` is the rig's model response
with the trial keys (:class:`feedrig.frf.LinearModel`: the plant's zero-order hold at the tick and
the firmware's discrete controller, the same response ``feedrig frf --model`` gives), milliseconds
per evaluation where a measurement on the simulated rig takes seconds. The model leaves out the
nonlinear parts (Coulomb friction, ripple, dead time, quantisation), as a measured FRF averages
them out. With both a step and an FRF, each block of residuals is divided by the square root of
its length, so both weigh alike whatever their sample counts.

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

from feedrig.gains import Gains
from feedrig.rig import StepTest, Trace, open_rig, resolve_rig
from feedrig.rig_overrides import derived_rig, get_key, rig_document

__all__ = ["CORRELATION_LIMIT", "FitResult", "FrfData", "fit_rig", "read_frf"]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
#: the responses an FRF CSV may hold (``feedrig frf --loop L --response R``)
FRF_LOOPS = ("position", "speed", "current")
FRF_RESPONSES = ("plant", "open", "closed", "sensitivity")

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
    rms_start_m: float | None  #: rms of the step residual [m] (None: no step fitted)
    rms_fit_m: float | None
    samples: int
    evaluations: int
    success: bool
    message: str
    identifiable: bool
    warnings: list[str] = field(default_factory=list)
    rig_file: str | None = None
    base_rig: str = ""
    amplitude_m: float = 0.0
    frf_points: int = 0
    rms_frf_start: float | None = None  #: rms of the FRF residuals (log ratio: nepers and radians)
    rms_frf_fit: float | None = None
    frf_response: str | None = None  #: the fitted response, the model's key (e.g. position.closed)

    def as_dict(self) -> dict[str, Any]:
        return {"fitted": self.fitted, "start": self.start,
                "bounds": {k: list(v) for k, v in self.bounds.items()}, "std_error": self.std_error,
                "ci95": {k: list(v) for k, v in self.ci95.items()}, "correlation": self.correlation,
                "keys": list(self.fitted), "rms_start_m": self.rms_start_m, "rms_fit_m": self.rms_fit_m,
                "samples": self.samples, "evaluations": self.evaluations, "success": self.success,
                "message": self.message, "identifiable": self.identifiable, "warnings": self.warnings,
                "rig_file": self.rig_file, "base_rig": self.base_rig, "amplitude_m": self.amplitude_m,
                "frf_points": self.frf_points, "frf_response": self.frf_response,
                "rms_frf_start": self.rms_frf_start, "rms_frf_fit": self.rms_frf_fit}


@dataclass(frozen=True)
class FrfData:
    """A measured frequency response: ``response`` of ``loop`` (as ``feedrig frf --loop
    --response`` names them; ``plant`` is current command -> encoder position in m/A) at
    ``frequency_hz``."""

    frequency_hz: FloatArray
    h: ComplexArray
    loop: str = "position"
    response: str = "closed"
    source: str = ""

    def __post_init__(self) -> None:
        if self.loop not in FRF_LOOPS:
            raise ValueError(f"frf: loop: one of {', '.join(FRF_LOOPS)} (got {self.loop!r})")
        if self.response not in FRF_RESPONSES:
            raise ValueError(f"frf: response: one of {', '.join(FRF_RESPONSES)} (got {self.response!r})")
        f, h = np.asarray(self.frequency_hz), np.asarray(self.h)
        if f.ndim != 1 or f.shape != h.shape or f.size < 3:
            raise ValueError(f"frf: needs matching 1-D frequency and response arrays of 3 points at least "
                             f"(got {f.shape} and {h.shape})")
        if not (np.all(np.isfinite(f)) and np.all(f > 0.0) and np.all(np.diff(f) > 0.0)):
            raise ValueError("frf: the frequencies must be finite, > 0 and increasing")
        if not (np.all(np.isfinite(h)) and np.all(h != 0.0)):
            raise ValueError("frf: every response value must be finite and non-zero (its log is fitted)")

    @property
    def model_key(self) -> str:
        """The key of :meth:`feedrig.frf.LinearModel.responses` for this response."""
        return "plant.encoder_m_per_a" if self.response == "plant" else f"{self.loop}.{self.response}"


def read_frf(path: str | Path, loop: str = "position", response: str = "closed") -> FrfData:
    """The CSV ``feedrig frf --csv-out`` (or ``--out DIR``'s frf.csv) writes: a header line with
    frequency_hz, magnitude_db, phase_deg (and optionally coherence, not used), one row per
    frequency, increasing; ``loop`` and ``response`` say what it measured (the CSV does not).
    ValueError naming the file, the line and the column."""
    from feedrig.frf import read_plant_csv

    f, h = read_plant_csv(path, option="frf")
    return FrfData(f, h, loop, response, str(path))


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


def fit_rig(rig: str | Path, trace: Trace | None, gains: Gains | Mapping[str, float], free: Sequence[str], *,
            frf: FrfData | None = None, bounds: Mapping[str, tuple[float, float]] | None = None,
            amplitude_m: float | None = None, payload_kg: float | None = None, channel: str = "encoder_m",
            max_evaluations: int = 200, progress: Callable[[int, float], None] | None = None) -> FitResult:
    """Fit the rig file's keys ``free`` (dotted names) to ``trace``'s step response and/or the
    frequency response ``frf`` (at least one of them).

    The measured samples from the step start (t >= 0) are compared with the simulated
    ``channel`` interpolated onto their times; the step's amplitude is ``amplitude_m`` or the
    reference's final value less its first. The FRF is compared with the rig's model response
    by the complex log ratio (module docstring). Default bounds: a quarter to four times the
    rig's value. The calibrated rig file is :func:`feedrig.rig_overrides.derived_rig` of the
    result. ``progress(evaluations, rms)``: rms of the step residual [m], or of the FRF's."""
    from scipy.optimize import least_squares
    from scipy.stats import t as student_t

    base = resolve_rig(rig)
    free = list(free)
    if trace is None and frf is None:
        raise ValueError("trace: give a measured step (--trace) or a frequency response (--frf), or both")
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
    g = gains if isinstance(gains, Gains) else Gains.from_dict(gains)
    t_m = y_m = np.zeros(0)
    amp = 0.0
    if trace is not None:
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
    if frf is not None and 2 * frf.frequency_hz.size < len(free) + 2:
        raise ValueError(f"frf: {frf.frequency_hz.size} frequencies, too few to fit {len(free)} keys")
    scale = np.array([abs(start[k]) if start[k] != 0.0 else max(abs(bnds[k][0]), abs(bnds[k][1])) for k in free])
    count = [0]
    n_step = int(t_m.size)
    n_frf = 0 if frf is None else 2 * int(frf.frequency_hz.size)
    # with both, each block weighs alike: divided by the square root of its length
    w_step = 1.0 if frf is None or trace is None else 1.0 / math.sqrt(n_step)
    w_frf = 1.0 if trace is None or frf is None else 1.0 / math.sqrt(n_frf)

    def step_residual(rig_path: Path) -> FloatArray:
        with open_rig(rig_path, payload_kg=payload_kg) as r:
            r.set_gains(g)
            tick = r.tick_s
            sim = r.run(StepTest(amplitude_m=amp, duration_s=float(t_m[-1]) + tick))
        if sim.faults:
            return np.full(t_m.shape, 10.0)  # a faulted candidate is far off, not a crash
        res = (np.interp(t_m, sim.t_s, sim[channel]) - y_m) / abs(amp)
        return np.where(np.isfinite(res), res, 10.0)

    def frf_residual(rig_path: Path) -> FloatArray:
        from feedrig.frf import LinearModel

        assert frf is not None
        h = LinearModel(rig_path, g, payload_kg).responses(frf.frequency_hz)[frf.model_key]
        with np.errstate(divide="ignore", invalid="ignore"):
            lr = np.log(h / frf.h)
        res = np.concatenate([lr.real, lr.imag])
        return np.where(np.isfinite(res), res, 10.0)

    def residual(z: FloatArray) -> FloatArray:
        rig_path = derived_rig(base, {k: float(v) for k, v in zip(free, z * scale)})
        count[0] += 1
        parts = []
        if trace is not None:
            parts.append(w_step * step_residual(rig_path))
        if frf is not None:
            parts.append(w_frf * frf_residual(rig_path))
        r = np.concatenate(parts)
        if progress is not None:
            first = parts[0] / (w_step if trace is not None else w_frf)
            progress(count[0], float(np.sqrt(np.mean(first * first))) * (abs(amp) if trace is not None else 1.0))
        return r

    def rms_parts(r: FloatArray) -> tuple[float | None, float | None]:
        """(rms of the step residual [m], rms of the FRF residual) of a residual vector."""
        step = frf_rms = None
        if trace is not None:
            step = float(np.sqrt(np.mean((r[:n_step] / w_step) ** 2))) * abs(amp)
        if frf is not None:
            frf_rms = float(np.sqrt(np.mean((r[n_step if trace is not None else 0:] / w_frf) ** 2)))
        return step, frf_rms

    z0 = np.array([start[k] for k in free]) / scale
    lo = np.array([bnds[k][0] for k in free]) / scale
    hi = np.array([bnds[k][1] for k in free]) / scale
    r0 = residual(z0)
    sol = least_squares(residual, z0, bounds=(lo, hi), method="trf", x_scale=1.0, diff_step=1e-4,
                        max_nfev=max_evaluations, xtol=1e-10, ftol=1e-10, gtol=1e-10)
    values = sol.x * scale
    n, p = n_step + n_frf, len(free)
    ssr = float(np.sum(sol.fun ** 2))
    s2 = ssr / max(n - p, 1)
    J = sol.jac * (1.0 / scale)[None, :]  # d(residual)/d(value) [per key unit]
    sv = np.linalg.svd(J, compute_uv=False)
    rcond = float(sv[-1] / sv[0]) if sv.size and sv[0] > 0 else 0.0
    warnings: list[str] = []
    if rcond < RCOND_LIMIT:
        cov = np.full((p, p), np.nan)
    else:
        cov = s2 * np.linalg.inv(J.T @ J)
    se = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    tq = float(student_t.ppf(0.975, max(n - p, 1)))
    data = "trace" if frf is None else ("frequency response" if trace is None else "trace and frequency response")
    identifiable = rcond >= RCOND_LIMIT
    for i in range(p):
        for j in range(i + 1, p):
            c = corr[i, j]
            if not np.isfinite(c) or abs(c) > CORRELATION_LIMIT:
                identifiable = False
                what = f"correlation {c:+.4f}" if np.isfinite(c) else "J^T J singular"
                warnings.append(f"{free[i]} and {free[j]} trade off ({what}): this {data} cannot tell them apart; "
                                f"fix one of them (or fit to a test that separates them)")
    if rcond < RCOND_LIMIT and not warnings:
        warnings.append(f"the keys are not identifiable from this {data} (reciprocal condition {rcond:.2e})")
    for k, v in zip(free, values):
        lo_k, hi_k = bnds[k]
        if math.isclose(v, lo_k, rel_tol=1e-6) or math.isclose(v, hi_k, rel_tol=1e-6):
            warnings.append(f"{k}: the fit ended at its bound ({v:g} of {lo_k:g}:{hi_k:g}); widen --bounds")
    fitted = {k: float(v) for k, v in zip(free, values)}
    out_rig = derived_rig(base, fitted)
    rms0, rms1 = rms_parts(r0), rms_parts(sol.fun)
    return FitResult(
        fitted=fitted, start=start, bounds=bnds,
        std_error={k: float(s) for k, s in zip(free, se)},
        ci95={k: (float(v - tq * s), float(v + tq * s)) for k, v, s in zip(free, values, se)},
        correlation=[[float(x) for x in row] for row in corr],
        rms_start_m=rms0[0], rms_fit_m=rms1[0],  # type: ignore[arg-type]
        samples=n_step, evaluations=count[0], success=bool(sol.success), message=str(sol.message),
        identifiable=identifiable, warnings=warnings, rig_file=str(out_rig), base_rig=str(base), amplitude_m=amp,
        frf_points=n_frf // 2, rms_frf_start=rms0[1], rms_frf_fit=rms1[1],
        frf_response=None if frf is None else frf.model_key)
