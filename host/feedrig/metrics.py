"""Step- and sine-response metrics and the paper's fitness (Eq. 5).

One implementation for simulated and measured traces.  All inputs are 1-D
arrays on a uniform time grid ``t_s`` (seconds); positions in metres, current in
amperes.  The definitions follow docs/tuning.md exactly:

* ``e = r - y``; IAE = integral |e| dt; ITAE = integral (t - t0)|e| dt;
  ISO = integral u_plus^2 dt with ``u_plus = max(sign(A) * (y - r), 0)``, i.e.
  the part of the response past the target in the direction of the step.
  Integrals use the trapezoid rule over the samples from the step start ``t0``
  to the end of the trace.
* Settling time: the first time after ``t0`` after which ``|y - r_final|`` stays
  within ``band * |A|`` until the end, linearly interpolated between the last
  sample outside and the first sample inside for the rest of the trace.  A
  response outside the band at the last sample has not settled: it scores the
  test length ``t_end - t0`` and ``settled = False``.
* Fitness (maximised): ``F = 1 / (w1*IAE + w2*ISO + w3*t_u)``; since ISO is
  exactly zero when ``y <= r`` everywhere this is the paper's two-branch Eq. 5.
  A faulted run or a trace with non-finite samples has ``F = 0``.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Protocol, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "W1_DEFAULT",
    "W2_DEFAULT",
    "W3_DEFAULT",
    "PEAK_TOL",
    "STEP_KEYS",
    "TraceLike",
    "fitness",
    "step_metrics",
    "sine_metrics",
    "step_report",
    "sine_report",
    "peak_overshoot",
    "oscillation_pp",
    "vibration_metrics",
]

W1_DEFAULT = 0.999
W2_DEFAULT = 10.0
W3_DEFAULT = 1.0

#: Smallest denominator of the fitness; guards a (physically impossible)
#: perfect response with IAE = ISO = t_u = 0 from producing an infinite fitness.
FITNESS_DENOMINATOR_FLOOR = 1e-12

FloatArray = NDArray[np.float64]


class TraceLike(Protocol):
    """What the trace-level reports read of a recorded test (``feedrig.Trace`` is one):
    the time base, the channels by name, the faults and the run's metadata. A protocol, so
    that the metrics need nothing above them (the rig layer imports the metrics, never the
    reverse)."""

    channels: Mapping[str, FloatArray]
    faults: Sequence[str]
    metadata: Mapping[str, Any]

    @property
    def t_s(self) -> FloatArray: ...

    @property
    def sample_period_s(self) -> float: ...

    @property
    def tick_s(self) -> float: ...

    def __getitem__(self, name: str) -> FloatArray: ...


def _trapz(y: FloatArray, x: FloatArray) -> float:
    return _trapz_dx(y, np.diff(x))


def _trapz_dx(y: FloatArray, dx: FloatArray) -> float:
    """Trapezoid rule with the sample spacings ``dx = diff(x)`` given."""
    if y.size < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * dx))


def _as_1d(name: str, a: ArrayLike) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array (got shape {arr.shape})")
    return arr


def _check_time(t: FloatArray) -> float:
    """Return the sample period; raise ValueError unless ``t`` is uniform."""
    return _check_time_dt(t)[0]


def _check_time_dt(t: FloatArray) -> tuple[float, FloatArray]:
    """The sample period and ``diff(t)``; raise ValueError unless ``t`` is uniform."""
    if t.size < 2:
        raise ValueError(f"t_s must hold at least 2 samples (got {t.size})")
    if not np.isfinite(t).all():
        raise ValueError("t_s must be finite")
    dt = np.diff(t)
    period = float((t[-1] - t[0]) / (t.size - 1))
    if period <= 0.0 or (dt <= 0.0).any():
        raise ValueError("t_s must be strictly increasing")
    if np.abs(dt - period).max() > 1e-6 * period:
        raise ValueError(
            "t_s must have a uniform sample period (deviation > 1e-6 of the period)"
        )
    return period, dt


def _check_same_length(n: int, **arrays: FloatArray | None) -> None:
    for name, arr in arrays.items():
        if arr is not None and arr.size != n:
            raise ValueError(f"{name} must have the same length as t_s ({arr.size} != {n})")


def fitness(
    iae: float,
    iso: float,
    t_u: float,
    *,
    w1: float = W1_DEFAULT,
    w2: float = W2_DEFAULT,
    w3: float = W3_DEFAULT,
    faulted: bool = False,
) -> float:
    """Paper Eq. 5, maximised: ``1 / (w1*IAE + w2*ISO + w3*t_u)``.

    ``iso`` is zero when the response never passes the target, which gives the
    paper's first branch ``1 / (w1*IAE + w3*t_u)``.  Returns 0.0 for a faulted
    run or any non-finite input.  The denominator is floored at
    ``FITNESS_DENOMINATOR_FLOOR``.
    """
    for name, w in (("w1", w1), ("w2", w2), ("w3", w3)):
        if not (math.isfinite(w) and w >= 0.0):
            raise ValueError(f"{name} must be finite and >= 0 (got {w})")
    if faulted:
        return 0.0
    vals = (float(iae), float(iso), float(t_u))
    if not all(math.isfinite(v) for v in vals):
        return 0.0
    if any(v < 0.0 for v in vals):
        raise ValueError(f"iae, iso and t_u must be >= 0 (got {vals})")
    denom = w1 * vals[0] + w2 * vals[1] + w3 * vals[2]
    return 1.0 / max(denom, FITNESS_DENOMINATOR_FLOOR)


def _settling(
    t: FloatArray, dev: FloatArray, tol: float, t0: float
) -> tuple[float, bool]:
    """Settling time after ``t0`` for deviation ``dev = |y - r_final|``."""
    test_length = float(t[-1] - t0)
    outside = dev > tol
    if outside[-1]:
        return test_length, False
    idx = np.flatnonzero(outside)
    if idx.size == 0:
        return 0.0, True
    j = int(idx[-1])  # last sample outside; j + 1 is inside to the end
    d0 = dev[j] - tol
    d1 = dev[j + 1] - tol
    frac = d0 / (d0 - d1) if d0 != d1 else 1.0
    t_cross = t[j] + frac * (t[j + 1] - t[j])
    return float(t_cross - t0), True


def _first_crossing(t: FloatArray, z: FloatArray, level: float) -> float | None:
    """First time ``z`` reaches ``level`` (rising), linearly interpolated."""
    above = z >= level
    k = int(np.argmax(above))
    if not above[k]:
        return None
    if k == 0:
        return float(t[0])
    z0, z1 = z[k - 1], z[k]
    frac = (level - z0) / (z1 - z0) if z1 != z0 else 1.0
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def step_metrics(
    t_s: ArrayLike | Any,
    ref_m: ArrayLike | None = None,
    y_m: ArrayLike | None = None,
    current_a: ArrayLike | None = None,
    *,
    band: float = 0.02,
    step_start_s: float | None = None,
    initial_m: float | None = None,
    amplitude_m: float | None = None,
    faulted: bool = False,
    w1: float = W1_DEFAULT,
    w2: float = W2_DEFAULT,
    w3: float = W3_DEFAULT,
) -> dict[str, Any]:
    """Metrics of a step response.

    Defaults detected from ``ref_m``: the final reference ``r_final = ref[-1]``;
    the initial value ``ref[0]`` (or ``r_final - amplitude_m`` when the
    amplitude is given, or, when the reference is already at its final value at
    the first sample, ``y[0]`` -- a step at the first sample); the
    amplitude ``A = r_final - initial``; the step start is the first sample
    where ``ref`` departs from its initial value (``t[0]`` for a step at the
    first sample).  Any of them can be given explicitly.

    Returns a dict with the keys settling_time_s, settling_time_5pct_s, settled,
    settled_5pct, overshoot_pct, rise_time_s, rise_reached, iae, itae, iso,
    fitness, steady_state_error_m, peak_current_a (None without current),
    finite, faulted, step_start_s, amplitude_m, test_length_s.

    Given a recorded ``feedrig.Trace`` instead (``step_metrics(trace)``), it
    returns :func:`step_report` of it: these metrics on the encoder (and on the
    interferometer), with the trace's rig, link, gains and faults -- the keys of
    ``feedrig step --json``.
    """
    if hasattr(t_s, "channels") and ref_m is None and y_m is None:
        return step_report(t_s, amplitude_m=amplitude_m)
    if ref_m is None or y_m is None:
        raise ValueError("step_metrics needs t_s, ref_m and y_m arrays, or a Trace")
    t = _as_1d("t_s", t_s)
    r = _as_1d("ref_m", ref_m)
    y = _as_1d("y_m", y_m)
    cur = None if current_a is None else _as_1d("current_a", current_a)
    _check_same_length(t.size, ref_m=r, y_m=y, current_a=cur)
    _, dt = _check_time_dt(t)
    if not (math.isfinite(band) and 0.0 < band < 1.0):
        raise ValueError(f"band must be in (0, 1) (got {band})")
    if not np.isfinite(r).all():
        raise ValueError("ref_m must be finite")

    r_final = float(r[-1])
    # --- step start, initial value, amplitude ---------------------------------
    if initial_m is not None:
        initial = float(initial_m)
    elif amplitude_m is not None:
        initial = r_final - float(amplitude_m)
    else:
        initial = float(r[0])
        if initial == r_final:
            initial = float(y[0])  # step at the first sample: ref is constant
    amp = float(r_final - initial) if amplitude_m is None else float(amplitude_m)
    y_finite = bool(np.isfinite(y).all())
    if not math.isfinite(amp) and not y_finite and amplitude_m is None and initial_m is None:
        amp = math.nan  # step at the first sample read from a diverged y[0]
    elif not math.isfinite(amp) or amp == 0.0:
        raise ValueError(
            f"amplitude_m must be finite and nonzero (got {amp}); pass amplitude_m "
            "or a reference that steps"
        )
    if step_start_s is None:
        scale = max(abs(amp) if math.isfinite(amp) else 0.0, abs(float(r[0])), 1e-300)
        departs = np.abs(r - r[0]) > 1e-9 * scale
        t0 = float(t[int(np.argmax(departs))]) if np.any(departs) else float(t[0])
    else:
        t0 = float(step_start_s)
        if not (t[0] <= t0 < t[-1]):
            raise ValueError(
                f"step_start_s must be in [{t[0]}, {t[-1]}) (got {step_start_s})"
            )
    eps = 1e-9 * float(t[1] - t[0])
    # t is strictly increasing, so the window t >= t0 - eps is a suffix: views, no copies
    k0 = int(np.searchsorted(t, t0 - eps, side="left"))
    tw, rw, yw = t[k0:], r[k0:], y[k0:]
    dxw = dt[k0:]
    test_length = float(t[-1] - t0)
    sgn = -1.0 if amp < 0.0 else 1.0

    peak_current = None
    if cur is not None:
        peak_current = float(np.abs(cur).max())

    finite = bool(y_finite and (cur is None or np.isfinite(cur).all()))
    out: dict[str, Any] = {
        "step_start_s": t0,
        "amplitude_m": amp,
        "test_length_s": test_length,
        "finite": finite,
        "faulted": bool(faulted),
        "peak_current_a": peak_current,
    }
    if not y_finite:
        out.update(
            settling_time_s=test_length,
            settling_time_5pct_s=test_length,
            settled=False,
            settled_5pct=False,
            overshoot_pct=math.inf,
            rise_time_s=test_length,
            rise_reached=False,
            iae=math.inf,
            itae=math.inf,
            iso=math.inf,
            steady_state_error_m=math.nan,
            fitness=0.0,
        )
        return out

    e = rw - yw
    abs_e = np.abs(e)
    with np.errstate(over="ignore"):  # a finite but huge response integrates to inf
        iae = _trapz_dx(abs_e, dxw)
        itae = _trapz_dx((tw - t0) * abs_e, dxw)
        u_plus = np.maximum(sgn * (yw - rw), 0.0)
        iso = _trapz_dx(u_plus * u_plus, dxw)

    dev = np.abs(yw - r_final)
    ts2, settled2 = _settling(tw, dev, band * abs(amp), t0)
    ts5, settled5 = _settling(tw, dev, 0.05 * abs(amp), t0)

    overshoot = 100.0 * max(0.0, float(((yw - r_final) / amp).max()))

    z = (yw - initial) / amp  # normalised progress 0 -> 1
    t10 = _first_crossing(tw, z, 0.1)
    t90 = _first_crossing(tw, z, 0.9)
    if t10 is None or t90 is None:
        rise, rise_reached = test_length, False
    else:
        rise, rise_reached = max(0.0, t90 - t10), True

    n_tail = max(1, int(math.ceil(0.05 * y.size)))
    sse = r_final - float(np.mean(y[-n_tail:]))

    out.update(
        settling_time_s=ts2,
        settling_time_5pct_s=ts5,
        settled=settled2,
        settled_5pct=settled5,
        overshoot_pct=overshoot,
        rise_time_s=rise,
        rise_reached=rise_reached,
        iae=iae,
        itae=itae,
        iso=iso,
        steady_state_error_m=sse,
    )
    out["fitness"] = fitness(
        iae, iso, ts2, w1=w1, w2=w2, w3=w3, faulted=faulted or not finite
    )
    return out


def _fit_phasor(tw: FloatArray, x: FloatArray, omega: float) -> complex:
    """Least-squares ``x ~ a sin(wt) + b cos(wt) + c``; returns ``a + jb``.

    With that convention ``x = Im(P e^{jwt}) + c``, so ``angle(P)`` is the phase
    of the sinusoid relative to ``sin(wt)``.
    """
    basis = np.column_stack((np.sin(omega * tw), np.cos(omega * tw), np.ones_like(tw)))
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return complex(coef[0], coef[1])


def sine_metrics(
    t_s: ArrayLike, ref_m: ArrayLike, y_m: ArrayLike, frequency_hz: float
) -> dict[str, Any]:
    """Tracking of a sinusoidal reference at ``frequency_hz``.

    The first period after ``t[0]`` is the settle-in and is discarded; the
    analysis window is the largest whole number of periods after it.  Over that
    window a sinusoid plus offset is fitted by least squares to ``y`` and to
    ``r``; amplitude_ratio = |Y|/|R|, phase_lag_deg = angle(R) - angle(Y)
    wrapped to (-180, 180] (positive: y lags r).  peak_tracking_error_m =
    max|r - y| and rms_tracking_error_m = RMS(r - y) over the same window.
    Non-finite samples anywhere in ``y`` or ``r`` give NaN metrics and ``finite = False``.
    """
    t = _as_1d("t_s", t_s)
    r = _as_1d("ref_m", ref_m)
    y = _as_1d("y_m", y_m)
    _check_same_length(t.size, ref_m=r, y_m=y)
    period_s = _check_time(t)
    if not (math.isfinite(frequency_hz) and frequency_hz > 0.0):
        raise ValueError(f"frequency_hz must be finite and > 0 (got {frequency_hz})")
    period = 1.0 / frequency_hz
    start = float(t[0]) + period
    n_periods = int(math.floor((float(t[-1]) - start) / period + 1e-9))
    if n_periods < 1:
        raise ValueError(
            f"trace too short for frequency_hz={frequency_hz}: needs at least "
            f"{2 * period:g} s (one settle-in period and one analysis period), "
            f"has {float(t[-1] - t[0]):g} s"
        )
    end = start + n_periods * period
    tol = 1e-6 * period_s
    win = (t >= start - tol) & (t <= end + tol)
    # a whole number of periods in samples: drop the end sample if it repeats
    # the phase of the start sample
    idx = np.flatnonzero(win)
    if idx.size >= 2 and abs((t[idx[-1]] - t[idx[0]]) - n_periods * period) <= tol:
        idx = idx[:-1]
    tw, rw, yw = t[idx], r[idx], y[idx]
    if tw.size < 4:
        raise ValueError(
            f"too few samples per period for frequency_hz={frequency_hz} "
            f"(window has {tw.size} samples, need >= 4)"
        )
    out: dict[str, Any] = {
        "window_start_s": float(tw[0]),
        "window_periods": n_periods,
        "finite": bool(np.all(np.isfinite(y)) and np.all(np.isfinite(r))),
    }
    if not out["finite"]:
        out.update(
            amplitude_ratio=math.nan,
            phase_lag_deg=math.nan,
            peak_tracking_error_m=math.nan,
            rms_tracking_error_m=math.nan,
        )
        return out
    omega = 2.0 * math.pi * frequency_hz
    pr = _fit_phasor(tw, rw, omega)
    py = _fit_phasor(tw, yw, omega)
    if abs(pr) == 0.0:
        raise ValueError("ref_m has no component at frequency_hz")
    lag = math.degrees(np.angle(pr * np.conj(py)))
    if lag <= -180.0:
        lag += 360.0
    e = rw - yw
    out.update(
        amplitude_ratio=abs(py) / abs(pr),
        phase_lag_deg=float(lag),
        peak_tracking_error_m=float(np.max(np.abs(e))),
        rms_tracking_error_m=float(np.sqrt(np.mean(e * e))),
    )
    return out


# ---- a recorded test: the reports of `feedrig step` / `feedrig sine` ----------------------------

#: the headline step metrics, in table order
STEP_KEYS = ("settling_time_s", "overshoot_pct", "rise_time_s", "iae", "iso", "fitness",
             "steady_state_error_m", "peak_current_a")


def _meta(trace: TraceLike) -> dict[str, Any]:
    m = trace.metadata
    return {"rig": m.get("rig"), "link": m.get("link"), "gains": m.get("gains"),
            "payload_kg": m.get("payload_kg"), "seed": m.get("seed"), "faults": list(trace.faults),
            "limit_events": m.get("limit_events", []), "versions": m.get("versions"),
            # the trace's sampling: decimation > 1 when a long test was recorded whole at a lower rate
            "sample_period_s": trace.sample_period_s,
            "decimation": int(round(trace.sample_period_s / trace.tick_s)) if trace.tick_s > 0.0 else 1}


def step_report(trace: TraceLike, amplitude_m: float | None = None) -> dict[str, Any]:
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


def sine_report(trace: TraceLike, frequency_hz: float) -> dict[str, Any]:
    t = trace.t_s
    out: dict[str, Any] = dict(sine_metrics(t, trace["ref_m"], trace["encoder_m"], frequency_hz))
    if "interferometer_m" in trace.channels:
        out["interferometer"] = dict(sine_metrics(t, trace["ref_m"], trace["interferometer_m"], frequency_hz))
    cur = trace.channels.get("i_meas_a")
    out["peak_current_a"] = float(np.max(np.abs(cur))) if cur is not None and len(cur) else None
    out.update(_meta(trace))
    return out


# ---- sine peaks and step oscillation (the reproduce study's measures) ---------------------------

#: a peak above the reference amplitude by more than this fraction counts as an overshoot
PEAK_TOL = 1e-3


def peak_overshoot(t: np.ndarray, y: np.ndarray, amplitude_m: float, window_start_s: float | None = None) -> dict[str, Any]:
    """Peak of a sine response against the reference amplitude A (the
    reference is A sin(wt) around the position held, 0):
    ``peak_m = max |y|`` over the samples from ``window_start_s`` (default: all),
    ``peak_overshoot_pct = 100 (peak_m / A - 1)`` (negative: the peak falls
    short), ``overshoots = peak_m > (1 + PEAK_TOL) A``."""
    sel = np.ones_like(t, dtype=bool) if window_start_s is None else t >= window_start_s - 1e-12
    peak = float(np.max(np.abs(y[sel])))
    pct = 100.0 * (peak / amplitude_m - 1.0)
    return {"peak_m": peak, "peak_overshoot_pct": pct, "overshoots": bool(peak > (1.0 + PEAK_TOL) * amplitude_m)}


def _ptp(a: np.ndarray) -> float:
    return float(np.max(a) - np.min(a)) if a.size else math.nan


def oscillation_pp(t: np.ndarray, y: np.ndarray, amplitude_m: float) -> float:
    """Peak-to-peak of a step response about its target after it first
    passed it: the window starts at the first sample, after the response has
    reached the target A, at which it moves back (against the step direction,
    by more than 1e-9 of |A|) -- the first overshoot peak -- and runs to the
    end. 0 when the response never passes the target (a monotone approach
    has no oscillation about it)."""
    z = np.sign(amplitude_m) * y
    crossed = np.flatnonzero(z >= abs(amplitude_m))
    if crossed.size == 0:
        return 0.0
    dz = np.diff(z[crossed[0]:])
    back = np.flatnonzero(dz < -1e-9 * abs(amplitude_m))
    if back.size == 0:
        return 0.0
    k = crossed[0] + int(back[0])
    return _ptp(y[k:])


def vibration_metrics(tr: TraceLike, amplitude_m: float, encoder_settling_s: float | None) -> dict[str, Any]:
    """The vibration measures of a step (the reproduce study's payload study).

    * ``relative_pp_m``: peak-to-peak of interferometer - encoder over the
      whole test: the deformation and pitch of the table between the read
      head and the mirror (zero for a rigid body);
    * ``relative_residual_pp_m``: the same from the encoder's 2 % settling
      time to the end (None when the encoder never settled);
    * ``oscillation_pp_m[sensor]``: :func:`oscillation_pp` of that sensor's
      reading (the swing about the target from the first overshoot peak on).
    """
    t = tr.t_s
    d = tr["interferometer_m"] - tr["encoder_m"]
    out: dict[str, Any] = {
        "relative_pp_m": _ptp(d),
        "relative_residual_pp_m": _ptp(d[t >= encoder_settling_s]) if encoder_settling_s is not None else None,
        "oscillation_pp_m": {s: oscillation_pp(t, tr[ch], amplitude_m)
                             for s, ch in (("encoder", "encoder_m"), ("interferometer", "interferometer_m"))},
    }
    return out
