"""Frequency response of the axis, measured as a drive measures it, and its model.

The firmware injects, the trace records, the host estimates:

1. the drive's excitation generator (``ex_*`` parameters, firmware ``fr_excite.h``)
   adds a periodic signal (log chirp, PRBS or Schroeder multisine) of one period
   of ``N`` ticks at one point of the cascade: the current setpoint, the speed
   setpoint or the position reference, with the outer loops closed or open;
2. an excitation move (``kind "excite"``, the same lockstep procedure as a step)
   records the excitation and the loop signals the response needs; a
   measurement longer than one capture runs several moves;
3. the host drops the settling periods of each capture and estimates every
   signal's response to the excitation with H1 = S_dy / S_dd from averaged cross-
   and auto-spectra (``scipy.signal.csd`` / ``welch``; rectangular window of one
   excitation period per segment, no overlap, so the periodic excitation leaks
   nothing), with the coherence (``scipy.signal.coherence``). A response between
   two loop signals is the ratio of their H1 estimates (S_dy / S_du: the
   excitation is the only independent source, so the ratio holds with the other
   loops closed).

Responses of a loop with setpoint s, error e and feedback y (current: i_cmd,
i_err, i_fb; speed: v_cmd, v_err, v_fb; position: r, r - K_pf x, x):
open loop L = y / e (times K_pf for the position loop: the loop gain, the same
wherever the loop is broken), closed loop T = y / s, sensitivity S = e / s.
The plant: current command to encoder position, to encoder difference speed,
to interferometer and to measured current.

The model (:class:`LinearModel`) computes the same responses exactly from the
plant's zero-order-hold matrices (as the simulator runs them) and the
firmware's discrete blocks at the tick rate: the current and speed feedback
filters, both PIs (backward Euler), the encoder difference speed, the position
gain, the loop dividers (an averaging hold: exact for dividers of 1, an
approximation of the multirate loop otherwise).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from feedrig.optim.space import Gains

__all__ = [
    "FrfError", "FrfSettings", "Plan", "LinearModel", "plan_measurement", "measure", "estimate",
    "margins_from_open_loop", "closed_loop_bandwidth_hz", "resonances", "read_plant_csv",
    "plant_margins", "mechanics_features", "LOOPS", "RESPONSES", "SIGNALS", "WINDOW",
]

ComplexArray = NDArray[np.complex128]
FloatArray = NDArray[np.float64]

LOOPS = ("position", "speed", "current")
RESPONSES = ("plant", "open", "closed", "sensitivity")
SIGNALS = {"chirp": 1, "prbs": 2, "multisine": 3}
OPEN = {"none": 0, "position": 1, "speed": 2}
_POINT = {"current": 0, "speed": 1, "position": 2}
_AMP_PARAM = ("ex_current_a", "ex_speed_m_s", "ex_position_m")
_AMP_UNIT = ("A", "m/s", "m")
_DEFAULT_AMPLITUDE = (1.0, 2.0e-3, 1.0e-5)
_LIMIT_OF_POINT = ("i_limit_a", "v_limit_m_s", "following_error_m")
WINDOW = ("rectangular (boxcar) window of one excitation period per segment, no overlap, "
          "no detrending (linear detrending per segment with a loop open)")
#: the loops settle this long at the start of each move before periods are averaged (by default)
SETTLE_S = 0.2
#: faults that mean the excitation was too large (the others, e.g. a lost sample, fail the run)
_ENVELOPE_FAULTS = ("overcurrent", "following_error", "travel_limit", "nonfinite")
#: capture capacity of the drive's trace [samples, all channels together]
TRACE_CAPACITY = 65536

#: loop -> (setpoint, error, feedback) signals
_LOOP_SIGNALS = {
    "current": ("i_cmd_a", "i_err_a", "i_fb_a"),
    "speed": ("v_cmd_m_s", "v_err_m_s", "v_fb_m_s"),
    "position": ("ref_m", "pos_err_m", "encoder_m"),
}
#: plant outputs (name, signal, unit of the response)
PLANT_OUTPUTS = (
    ("encoder_m_per_a", "encoder_m", "m/A"),
    ("velocity_m_s_per_a", "v_est_m_s", "(m/s)/A"),
    ("interferometer_m_per_a", "interferometer_m", "m/A"),
    ("current_a_per_a", "i_meas_a", "A/A"),
)


class FrfError(ValueError):
    """Settings that cannot make a measurement (bad band, amplitude, CSV): exit status 2."""


# ---- settings and plan ------------------------------------------------------------------


@dataclass(frozen=True)
class FrfSettings:
    """What to measure. ``band_hz`` None: from twice the resolution to 0.45 of the sample rate
    of the loop at the injection point (at most 5 kHz); ``amplitude`` None: 1 A, 2 mm/s or
    10 um at the current, speed or position point."""

    loop: str = "position"
    response: str = "closed"
    signal: str = "multisine"
    band_hz: tuple[float, float] | None = None
    amplitude: float | None = None
    resolution_hz: float = 5.0
    averages: int = 3
    settle_periods: int | None = None  #: None: the periods that last SETTLE_S at least (1 at least)
    open_loops: str = "none"  #: plant only: loops opened while exciting the current setpoint

    def __post_init__(self) -> None:
        if self.loop not in LOOPS:
            raise FrfError(f"loop: one of {', '.join(LOOPS)} (got {self.loop!r})")
        if self.response not in RESPONSES:
            raise FrfError(f"response: one of {', '.join(RESPONSES)} (got {self.response!r})")
        if self.signal not in SIGNALS:
            raise FrfError(f"signal: one of {', '.join(SIGNALS)} (got {self.signal!r})")
        if self.open_loops not in OPEN:
            raise FrfError(f"open_loops: one of {', '.join(OPEN)} (got {self.open_loops!r})")
        if self.open_loops != "none" and self.response != "plant":
            raise FrfError("open_loops: only for the plant response (a loop's responses need it closed)")
        if not (math.isfinite(self.resolution_hz) and self.resolution_hz > 0.0):
            raise FrfError(f"resolution_hz: must be finite and > 0 (got {self.resolution_hz!r})")
        if not (isinstance(self.averages, int) and 2 <= self.averages <= 1000):
            raise FrfError(f"averages: an integer in [2, 1000] (got {self.averages!r})")
        if self.settle_periods is not None and not (isinstance(self.settle_periods, int)
                                                    and 1 <= self.settle_periods <= 100):
            raise FrfError(f"settle_periods: an integer in [1, 100] (got {self.settle_periods!r})")
        if self.amplitude is not None and not (math.isfinite(self.amplitude) and self.amplitude > 0.0):
            raise FrfError(f"amplitude: must be finite and > 0 (got {self.amplitude!r})")
        if self.band_hz is not None:
            lo, hi = self.band_hz
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
                raise FrfError(f"band_hz: needs 0 < low < high, both finite (got {lo:g},{hi:g})")

    @property
    def point(self) -> int:
        if self.response == "plant":
            return _POINT["current"]
        return _POINT[self.loop]


@dataclass(frozen=True)
class Plan:
    """How the measurement runs on the drive."""

    settings: FrfSettings
    point: int
    open_loops: int
    channels: tuple[str, ...]
    period_ticks: int
    decimation: int
    periods_per_test: int  #: including the settling periods
    tests: int
    band_hz: tuple[float, float]
    amplitude: float
    amplitude_unit: str
    tick_s: float
    settle_periods: int = 1
    params: dict[str, float] = field(default_factory=dict)

    @property
    def period_samples(self) -> int:
        return self.period_ticks // self.decimation

    @property
    def sample_rate_hz(self) -> float:
        return 1.0 / (self.tick_s * self.decimation)

    @property
    def resolution_hz(self) -> float:
        return 1.0 / (self.period_ticks * self.tick_s)

    @property
    def averages(self) -> int:
        return self.tests * (self.periods_per_test - self.settle_periods)

    def describe(self) -> dict[str, Any]:
        s = self.settings
        return {
            "loop": s.loop, "response": s.response, "signal": s.signal, "band_hz": list(self.band_hz),
            "amplitude": self.amplitude, "amplitude_unit": self.amplitude_unit,
            "injection_point": ("current setpoint", "speed setpoint", "position reference")[self.point],
            "open_loops": [k for k, v in OPEN.items() if v == self.open_loops][0],
            "resolution_hz": self.resolution_hz, "period_ticks": self.period_ticks,
            "decimation": self.decimation, "sample_rate_hz": self.sample_rate_hz,
            "settle_periods": self.settle_periods, "averages": self.averages, "tests": self.tests,
            "periods_per_test": self.periods_per_test, "channels": list(self.channels),
            "window": WINDOW, "estimator": "H1 = S_dy / S_dd against the excitation d (scipy.signal.csd, welch, "
                                           "coherence); loop responses as ratios S_dy / S_du",
            "drive_params": dict(self.params),
        }


def _prbs_clock_ticks(f_hi_hz: float, dt_s: float) -> int:
    """As the firmware's fr_excite_prbs_clock_ticks."""
    c = math.floor(1.0 / (2.5 * f_hi_hz * dt_s))
    return int(min(max(c, 1), 1_000_000))


def plan_measurement(settings: FrfSettings, drive_params: Mapping[str, float]) -> Plan:
    """The period, decimation and number of moves that give the resolution and averages asked
    for within the drive's trace capacity; FrfError for a band or amplitude the drive cannot take."""
    s = settings
    tick_s = float(drive_params["tick_s"])
    point = s.point
    div = int(drive_params["speed_div"] if point == 0 else drive_params["pos_div"])
    nyquist = 0.5 / (tick_s * div)
    if s.response == "plant":
        channels = ("excitation", "i_cmd_a", *(sig for _, sig, _ in PLANT_OUTPUTS))
    else:
        channels = ("excitation", *_LOOP_SIGNALS[s.loop])
    fs = 1.0 / tick_s
    n_min = max(8, int(round(fs / s.resolution_hz)))
    if s.band_hz is None:
        band = (2.0 * fs / n_min, min(0.45 * 2.0 * nyquist, 5000.0))
    else:
        band = (float(s.band_hz[0]), float(s.band_hz[1]))
    if not (0.0 < band[0] < band[1] < nyquist):
        raise FrfError(f"band_hz: must lie inside (0, {nyquist:g}) Hz, the Nyquist frequency of the loop at the "
                       f"injection point (got {band[0]:g},{band[1]:g})")
    if band[0] < fs / n_min:
        raise FrfError(f"band_hz: the low end {band[0]:g} Hz is below the resolution {fs / n_min:g} Hz "
                       "(ask for a finer resolution)")
    if s.signal == "prbs":
        c = _prbs_clock_ticks(band[1], tick_s)
        m = 3
        while (2**m - 1) * c < n_min and m < 24:
            m += 1
        period = (2**m - 1) * c
    else:
        period = n_min
    cap = TRACE_CAPACITY // len(channels)
    settle = s.settle_periods if s.settle_periods is not None else max(1, math.ceil(SETTLE_S / (period * tick_s)))
    decimation = 1
    if (settle + 1) * period > cap:
        # one capture cannot hold a period after the settling ones: record every D-th tick. Only the
        # multisine's spectrum lies wholly inside the band (its response too), so only it survives
        decimation = math.ceil((settle + 1) * period / cap)
        while (settle + 1) * math.ceil(period / decimation) > cap:  # the period rounded up to whole samples
            decimation += 1
        if s.signal != "multisine":
            raise FrfError(f"resolution_hz: {s.resolution_hz:g} Hz needs periods of {period} ticks, longer than a "
                           f"capture of {cap} samples holds; only the multisine can then be recorded decimated "
                           "(--signal multisine), or ask for a coarser resolution")
        period = int(math.ceil(period / decimation) * decimation)
        if band[1] >= 0.8 * 0.5 / (tick_s * decimation):
            raise FrfError(f"band_hz: {band[1]:g} Hz is above 0.8 of the Nyquist frequency of the trace recorded "
                           f"every {decimation} ticks for this resolution ({0.4 / (tick_s * decimation):g} Hz)")
    per_test = min(settle + s.averages, cap * decimation // period)
    tests = math.ceil(s.averages / (per_test - settle))
    amp = float(s.amplitude) if s.amplitude is not None else _DEFAULT_AMPLITUDE[point]
    limit_name = _LIMIT_OF_POINT[point]
    limit = float(drive_params.get(limit_name, math.inf))
    if point == 0:
        limit = min(limit, float(drive_params.get("overcurrent_a", math.inf)))
    if amp >= limit:
        raise FrfError(f"amplitude: {amp:g} {_AMP_UNIT[point]} at the {('current', 'speed', 'position')[point]} "
                       f"point reaches the drive's envelope ({limit_name} {limit:g}); lower --amplitude")
    params = {
        "ex_signal": float(SIGNALS[s.signal]), "ex_point": float(point),
        "ex_open": float(OPEN[s.open_loops]), _AMP_PARAM[point]: amp,
        "ex_f_lo_hz": band[0], "ex_f_hi_hz": band[1], "ex_period_ticks": float(period),
    }
    return Plan(s, point, OPEN[s.open_loops], channels, period, decimation, per_test, tests, band, amp,
                _AMP_UNIT[point], tick_s, settle, params)


# ---- measurement ---------------------------------------------------------------------------


def measure(rig: Any, plan: Plan, *, progress: Callable[[str], None] | None = None) -> list[Any]:
    """Run the plan's excitation moves on an open rig (gains already set); the traces. A fault or
    a limit event (the excitation drove the axis into its envelope) raises FrfError."""
    from feedrig.rig import DriveError, ParamRefused

    try:
        rig.set_params(plan.params)
    except ParamRefused as e:
        raise FrfError(f"{e.param}: the drive refused the excitation: {e.reason}") from None
    test = ExciteTest(duration_s=plan.periods_per_test * plan.period_ticks * plan.tick_s)
    traces = []
    try:
        for k in range(plan.tests):
            if progress is not None:
                progress(f"frf: move {k + 1} of {plan.tests} ({plan.periods_per_test} periods of "
                         f"{plan.period_ticks} ticks)")
            tr = rig.run(test, channels=plan.channels, decimation=plan.decimation)
            envelope = [f for f in tr.faults if f in _ENVELOPE_FAULTS]
            if envelope or tr.metadata.get("limit_events"):
                what = ", ".join([*envelope, *(f"{x} limit" for x in tr.metadata.get("limit_events") or [])])
                raise FrfError(f"amplitude: {plan.amplitude:g} {plan.amplitude_unit} drove the axis into its "
                               f"envelope ({what}); lower --amplitude")
            if tr.faults:  # not the excitation's doing (a lost sample, the link): the run failed
                raise DriveError(f"frf: the drive faulted during move {k + 1}: {', '.join(tr.faults)}")
            traces.append(tr)
    finally:
        rig.set_params({"ex_signal": 0.0})
    return traces


@dataclass(frozen=True)
class ExciteTest:
    """The drive's excitation move: hold the position and run the excitation (ex_* parameters)."""

    duration_s: float = 0.2
    kind = "excite"

    def move_args(self) -> dict[str, float]:
        return {"amplitude_m": 0.0, "duration_s": self.duration_s}


@dataclass
class Estimate:
    frequency_hz: FloatArray
    responses: dict[str, ComplexArray]
    coherence: dict[str, FloatArray]


def estimate(traces: Sequence[Any], plan: Plan, *, kpf: float = 1.0) -> Estimate:
    """H1 estimates of every response of the plan at the excited bins inside the band."""
    from scipy import signal as sps

    n = plan.period_samples
    skip = plan.settle_periods * n
    keep = (plan.periods_per_test - plan.settle_periods) * n
    data = {ch: np.concatenate([np.asarray(tr[ch], dtype=np.float64)[skip:skip + keep] for tr in traces])
            for ch in plan.channels}
    kw = dict(fs=plan.sample_rate_hz, window="boxcar", nperseg=n, noverlap=0,
              detrend=("linear" if plan.open_loops else False))
    d = data["excitation"]
    f, pdd = sps.welch(d, scaling="spectrum", **kw)
    cross = {}
    coh = {}
    for ch in plan.channels[1:]:
        _, cross[ch] = sps.csd(d, data[ch], scaling="spectrum", **kw)
        with np.errstate(divide="ignore", invalid="ignore"):  # bins without excitation: 0/0
            _, coh[ch] = sps.coherence(d, data[ch], **kw)
    lo, hi = plan.band_hz
    sel = (f >= lo * (1 - 1e-9)) & (f <= hi * (1 + 1e-9)) & (pdd > 1e-8 * float(np.max(pdd)))
    f = f[sel]
    resp: dict[str, ComplexArray] = {}
    cohs: dict[str, FloatArray] = {}

    def ratio(name: str, num: str, den: str, scale: float = 1.0) -> None:
        resp[name] = scale * cross[num][sel] / cross[den][sel]
        cohs[name] = np.minimum(coh[num][sel], coh[den][sel])

    if plan.settings.response == "plant":
        for name, sig, _ in PLANT_OUTPUTS:
            ratio(name, sig, "i_cmd_a")
    else:
        sp, er, fb = _LOOP_SIGNALS[plan.settings.loop]
        ratio("open", fb, er, kpf if plan.settings.loop == "position" else 1.0)
        ratio("closed", fb, sp)
        ratio("sensitivity", er, sp)
    return Estimate(f, resp, cohs)


# ---- the linear model -----------------------------------------------------------------------


class LinearModel:
    """The rig's linear plant and the firmware's discrete controller at the tick rate."""

    def __init__(self, rig_path: str | Path, gains: Gains, payload_kg: float | None = None,
                 params: Mapping[str, float] | None = None) -> None:
        from feedrig import _native

        pm = _native.plant_model(str(rig_path), payload_kg)
        self.ad = np.asarray(pm["ad"], dtype=np.float64)
        self.bd = np.asarray(pm["bd"], dtype=np.float64)
        self.c = {"encoder": np.asarray(pm["c_encoder"]), "interferometer": np.asarray(pm["c_interferometer"]),
                  "current": np.asarray(pm["c_current"])}
        self.tick_s = float(pm["tick_s"])
        self.lag_s = float(pm["lag_s"])
        self.interferometer_divider = int(pm["interferometer_divider"])
        coulomb, ripple, dead, bus, enc_res = pm["nonlinear"]
        self.nonlinear = {k: v for k, v in (("coulomb_n", coulomb), ("ripple_n", ripple), ("dead_time_s", dead),
                                             ("encoder_resolution_m", enc_res)) if v > 0.0}
        if math.isfinite(bus):
            self.nonlinear["bus_voltage_v"] = bus
        p = dict(pm["params"])
        if params:
            p.update(params)
        p.update(gains.as_dict())
        self.params = p

    def _filters(self, zv: ComplexArray, path: str) -> ComplexArray | float:
        """The firmware's biquads of one path at the speed loop's rate (docs/filters.md): ``i`` the
        current setpoint (i_filt1, i_filt2), ``v`` the speed feedback (v_filt1, v_filt2); the design
        is the firmware's own (``_native.biquad_coefficients``); 1 when they are off."""
        p = self.params
        h: ComplexArray | float = 1.0
        names = ("i_filt1", "i_filt2") if path == "i" else ("v_filt1", "v_filt2")
        dt = self.tick_s * int(p["speed_div"])
        for n in names:
            kind = int(p.get(f"{n}_type", 0.0))
            if kind == 0:
                continue
            from feedrig import _native

            b, a = _native.biquad_coefficients(kind, p[f"{n}_f_hz"], p[f"{n}_zeta"], p[f"{n}_width_hz"],
                                               p[f"{n}_depth_db"], dt)
            h = h * (b[0] + b[1] * zv + b[2] * zv * zv) / (a[0] + a[1] * zv + a[2] * zv * zv)
        return h

    def setpoint_filter(self, f_hz: FloatArray) -> ComplexArray | float:
        """The current-setpoint filters' response at f_hz (1 when they are off)."""
        zv = np.exp(-2j * np.pi * np.asarray(f_hz, dtype=np.float64) * self.tick_s * int(self.params["speed_div"]))
        return self._filters(zv, "i")

    def feedback_filter(self, f_hz: FloatArray) -> ComplexArray | float:
        """The speed-feedback filters' response at f_hz (1 when they are off)."""
        zv = np.exp(-2j * np.pi * np.asarray(f_hz, dtype=np.float64) * self.tick_s * int(self.params["speed_div"]))
        return self._filters(zv, "v")

    # blocks of the firmware, functions of z^-1 (zi) on the tick grid
    def _blocks(self, zi: ComplexArray) -> dict[str, ComplexArray]:
        p, dt = self.params, self.tick_s
        dv, dp = int(p["speed_div"]), int(p["pos_div"])
        dts = dt * dv
        zv = zi**dv
        a_i = math.exp(-dt / p["tif_s"])
        a_v = math.exp(-dts / p["tvf_s"])
        return {
            "Fi": p["ka"] * (1.0 - a_i) / (1.0 - a_i * zi),
            "Ci": p["ki"] + p["ki"] / p["ti_s"] * dt / (1.0 - zi),
            "D": (1.0 - zv) / dts,
            "Fv": p["kvf"] * (1.0 - a_v) / (1.0 - a_v * zv),
            "Cv": p["kv"] + p["kv"] / p["tv_s"] * dts / (1.0 - zv),
            "Hv": _hold(zi, dv),
            "Hp": _hold(zi, dp),
        }

    def plant(self, f_hz: FloatArray) -> dict[str, ComplexArray]:
        """u_in -> current, encoder, interferometer."""
        z = np.exp(2j * np.pi * np.asarray(f_hz, dtype=np.float64) * self.tick_s)
        nx = self.ad.shape[0]
        m = z[:, None, None] * np.eye(nx)[None, :, :] - self.ad[None, :, :]
        x = np.linalg.solve(m, np.broadcast_to(self.bd, (len(z), nx))[..., None])[..., 0]
        out = {k: x @ c for k, c in self.c.items()}
        if self.interferometer_divider > 1:
            out["interferometer"] = out["interferometer"] * _hold(1.0 / z, self.interferometer_divider)
        return out

    def responses(self, f_hz: FloatArray, plant: Mapping[str, ComplexArray] | None = None) -> dict[str, ComplexArray]:
        """Every response at f_hz: '<loop>.open/closed/sensitivity' and 'plant.<output>'. ``plant``:
        ``self.plant(f_hz)`` computed before (it does not depend on the gains)."""
        f = np.asarray(f_hz, dtype=np.float64)
        z = np.exp(2j * np.pi * f * self.tick_s)
        zi = 1.0 / z
        b = self._blocks(zi)
        pl = self.plant(f) if plant is None else plant
        p = self.params
        kpwm = p["kpwm"]
        li = b["Fi"] * b["Ci"] * kpwm * pl["current"]
        g = kpwm * b["Ci"] / (1.0 + li)  # u_in per i_cmd
        px = pl["encoder"]
        nf = self.setpoint_filter(f)
        lv = b["Cv"] * b["Hv"] * nf * g * px * b["D"] * b["Fv"] * self.feedback_filter(f)
        gv = b["Cv"] * b["Hv"] * nf * g / (1.0 + lv)  # u_in per v_cmd
        lp = p["kp"] * p["kpf"] * b["Hp"] * gv * px
        # a loop run every d ticks samples its setpoint: the closed loop and the sensitivity (against
        # the setpoint as traced every tick) carry the hold once more (1 for d = 1)
        hv, hp = b["Hv"], b["Hp"]
        return {
            "current.open": li, "current.closed": li / (1.0 + li), "current.sensitivity": 1.0 / (1.0 + li),
            "speed.open": lv, "speed.closed": hv * lv / (1.0 + lv), "speed.sensitivity": hv / (1.0 + lv),
            "position.open": lp, "position.closed": hp * p["kp"] * hp * gv * px / (1.0 + lp),
            "position.sensitivity": hp / (1.0 + lp),
            "plant.encoder_m_per_a": px * g, "plant.velocity_m_s_per_a": b["D"] * px * g,
            "plant.interferometer_m_per_a": pl["interferometer"] * g, "plant.current_a_per_a": pl["current"] * g,
        }

    def response(self, loop: str, response: str, f_hz: FloatArray) -> ComplexArray:
        key = "plant.encoder_m_per_a" if response == "plant" else f"{loop}.{response}"
        return self.responses(f_hz)[key]

    def nyquist_hz(self) -> float:
        return 0.5 / self.tick_s

    def margins(self, loop: str) -> dict[str, float | None]:
        """Margins, bandwidth and peak sensitivity of a loop, on a dense grid refined by root finding."""
        f = np.geomspace(0.1, self.nyquist_hz() * 0.9999, 6000)
        r = self.responses(f)

        def ev(key: str) -> Callable[[float], complex]:
            return lambda x: complex(self.responses(np.array([x]))[key][0])

        m = margins_from_open_loop(f, r[f"{loop}.open"], ev(f"{loop}.open"))
        m["bandwidth_hz"] = closed_loop_bandwidth_hz(f, r[f"{loop}.closed"], ev(f"{loop}.closed"))
        s_mag = np.abs(r[f"{loop}.sensitivity"])
        m["peak_sensitivity_db"] = float(20 * np.log10(np.max(s_mag)))
        return m


def _hold(zi: ComplexArray | complex, d: int) -> Any:
    """A value held for d ticks, seen at the tick rate: the average of d delays (1 for d = 1)."""
    if d <= 1:
        return np.ones_like(zi)
    return sum(zi**k for k in range(d)) / d


# ---- margins, bandwidth, resonances ------------------------------------------------------------


def _cross(f: FloatArray, g: FloatArray, fn: Callable[[float], float] | None) -> list[float]:
    """Frequencies where g changes sign: interpolated in log f, refined with fn by brentq."""
    from scipy.optimize import brentq

    out = []
    idx = np.where(np.diff(np.sign(g)) != 0)[0]
    for i in idx:
        if not (np.isfinite(g[i]) and np.isfinite(g[i + 1])):
            continue
        if fn is not None:
            try:
                out.append(float(brentq(fn, f[i], f[i + 1], xtol=1e-12 * f[i])))
                continue
            except ValueError:
                pass
        lf = np.log(f[i]) + (np.log(f[i + 1]) - np.log(f[i])) * g[i] / (g[i] - g[i + 1])
        out.append(float(np.exp(lf)))
    return out


def _interp_complex(f: FloatArray, h: ComplexArray, x: float) -> complex:
    """h at x, interpolating magnitude (dB) and unwrapped phase linearly in log f."""
    lf = np.log(f)
    mag = np.interp(np.log(x), lf, np.log(np.abs(h)))
    ph = np.interp(np.log(x), lf, np.unwrap(np.angle(h)))
    return complex(np.exp(mag) * np.exp(1j * ph))


def margins_from_open_loop(f: FloatArray, loop: ComplexArray,
                           fn: Callable[[float], complex] | None = None) -> dict[str, float | None]:
    """Gain and phase margins of an open loop response (as python-control's stability_margins
    chooses them: the gain margin closest to 0 dB, the phase margin smallest in magnitude).
    ``fn`` evaluates the open loop exactly (a model) to refine the crossings."""
    f = np.asarray(f, dtype=np.float64)
    h = np.asarray(loop, dtype=np.complex128)
    ev = fn if fn is not None else (lambda x: _interp_complex(f, h, x))
    # phase crossings: angle(-L) changes sign with Re L <= 0
    g180 = np.angle(-h)
    w180 = [x for x in _cross(f, g180, lambda x: float(np.angle(-ev(x)))) if ev(x).real <= 0.0]
    # angle(-L) also jumps from pi to -pi where L crosses the positive real axis: not a crossing
    w180 = [x for x in w180 if abs(np.angle(-ev(x))) < 0.5]
    wc = _cross(f, np.abs(h) - 1.0, lambda x: abs(ev(x)) - 1.0)
    gm_db = pm = wgc = wpc = None
    if w180:
        gms = [1.0 / abs(ev(x)) for x in w180]
        i = int(np.argmin([abs(math.log(g)) for g in gms]))
        gm_db, wpc = 20.0 * math.log10(gms[i]), w180[i]
    if wc:
        pms = [float(np.remainder(np.angle(ev(x), deg=True), 360.0) - 180.0) for x in wc]
        i = int(np.argmin(np.abs(pms)))
        pm, wgc = pms[i], wc[i]
    return {"gain_margin_db": gm_db, "phase_margin_deg": pm, "gain_crossover_hz": wgc,
            "phase_crossover_hz": wpc}


def closed_loop_bandwidth_hz(f: FloatArray, closed: ComplexArray,
                             fn: Callable[[float], complex] | None = None) -> float | None:
    """The first frequency where |T| falls below -3 dB (1/sqrt 2 of the unit DC gain)."""
    g = np.abs(closed) - 1.0 / math.sqrt(2.0)
    below = np.where(g < 0.0)[0]
    if len(below) == 0 or below[0] == 0:
        return None
    i = int(below[0]) - 1
    xs = _cross(f[i:i + 2], g[i:i + 2], None if fn is None else (lambda x: abs(fn(x)) - 1.0 / math.sqrt(2.0)))
    return xs[0] if xs else None


def resonances(f: FloatArray, h: ComplexArray, prominence_db: float = 3.0) -> dict[str, list[dict[str, float]]]:
    """Resonances (peaks) and antiresonances (dips) of |h| with frequency (parabolic interpolation
    in log f) and damping ratio by the half-power (-3 dB) bandwidth, zeta = (f2 - f1) / (2 f0)."""
    from scipy.signal import find_peaks

    f = np.asarray(f, dtype=np.float64)
    mag = 20.0 * np.log10(np.abs(np.asarray(h)))
    out: dict[str, list[dict[str, float]]] = {"resonances": [], "antiresonances": []}
    for key, sgn in (("resonances", 1.0), ("antiresonances", -1.0)):
        y = sgn * mag
        idx, _ = find_peaks(y, prominence=prominence_db)
        for i in idx:
            f0, y0 = float(f[i]), float(y[i])
            if 0 < i < len(f) - 1:
                lf = np.log(f[i - 1:i + 2])
                a, b, c = np.polyfit(lf - lf[1], y[i - 1:i + 2], 2)
                if a < 0:
                    x = -b / (2 * a)
                    f0, y0 = float(np.exp(lf[1] + x)), float(c - b * b / (4 * a))
            lo = i
            while lo > 0 and y[lo] > y0 - 3.0:
                lo -= 1
            hi = i
            while hi < len(f) - 1 and y[hi] > y0 - 3.0:
                hi += 1
            zeta = None
            if y[lo] <= y0 - 3.0 and y[hi] <= y0 - 3.0:
                f1 = float(np.interp(y0 - 3.0, [y[lo], y[lo + 1]], [f[lo], f[lo + 1]]))
                f2 = float(np.interp(y0 - 3.0, [y[hi], y[hi - 1]], [f[hi], f[hi - 1]]))
                zeta = (f2 - f1) / (2.0 * f0)
            out[key].append({"frequency_hz": f0, "damping_ratio": zeta, "magnitude_db": sgn * y0})
    return out


def mechanics_features(f: FloatArray, x_per_icmd: ComplexArray, i_per_icmd: ComplexArray,
                       prominence_db: float = 0.3) -> dict[str, list[dict[str, float]]]:
    """Resonances and antiresonances of the mechanics alone: the accelerance per measured
    current, (j 2 pi f)^2 x / i (the closed current loop and the rigid-body slope taken out), where
    a lightly damped mode stands out even when it hardly bends the position response."""
    f = np.asarray(f, dtype=np.float64)
    acc = np.asarray(x_per_icmd) / np.asarray(i_per_icmd) * (2j * np.pi * f) ** 2
    return resonances(f, acc, prominence_db)


# ---- a measured plant (CSV) with the firmware's controller -------------------------------------


def read_plant_csv(path: str | Path, option: str = "--plant-frf") -> tuple[FloatArray, ComplexArray]:
    """A plant response current command -> encoder position (or any response `feedrig frf
    --csv-out` writes): columns frequency_hz, magnitude_db (re 1 m/A), phase_deg, other columns
    (coherence) ignored; FrfError naming ``option``, the line and field on bad input."""
    import csv

    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise FrfError(f"{option}: cannot read {path}: {e.strerror}") from None
    rows = list(csv.reader(line for line in text.splitlines() if line.strip() and not line.startswith("#")))
    if not rows:
        raise FrfError(f"{option}: {path}: empty file")
    head = [h.strip() for h in rows[0]]
    need = ("frequency_hz", "magnitude_db", "phase_deg")
    if not all(n in head for n in need):
        raise FrfError(f"{option}: {path}: header lacks {', '.join(n for n in need if n not in head)} "
                       "(columns frequency_hz, magnitude_db, phase_deg)")
    cols = [head.index(n) for n in need]
    vals = []
    for ln, r in enumerate(rows[1:], start=2):
        try:
            v = [float(r[c]) for c in cols]
        except (ValueError, IndexError):
            raise FrfError(f"{option}: {path}: line {ln}: expected numbers in {', '.join(need)}") from None
        for name, x in zip(need, v):
            if not math.isfinite(x):
                raise FrfError(f"{option}: {path}: line {ln}: {name}: not a finite number ({x})")
        if v[0] <= 0.0:
            raise FrfError(f"{option}: {path}: line {ln}: frequency_hz: must be > 0 (got {v[0]:g})")
        if vals and v[0] <= vals[-1][0]:
            raise FrfError(f"{option}: {path}: line {ln}: frequency_hz: must increase strictly "
                           f"({v[0]:g} after {vals[-1][0]:g})")
        vals.append(v)
    if len(vals) < 3:
        raise FrfError(f"{option}: {path}: needs at least 3 rows (got {len(vals)})")
    a = np.array(vals)
    h = 10.0 ** (a[:, 1] / 20.0) * np.exp(1j * np.deg2rad(a[:, 2]))
    return a[:, 0], h


def plant_margins(model: LinearModel, f: FloatArray, plant_x_per_icmd: ComplexArray,
                  plant_i_per_icmd: ComplexArray | None = None) -> dict[str, dict[str, Any]]:
    """The speed and position loops (and the current loop, given the measured current response)
    closed around a measured plant by the firmware's controller blocks of ``model`` (its gains)."""
    f = np.asarray(f, dtype=np.float64)
    nyq = model.nyquist_hz()
    if not (f[0] > 0.0 and f[-1] < nyq):
        raise FrfError(f"--plant-frf: frequencies must lie inside (0, {nyq:g}) Hz, the tick's Nyquist frequency "
                       f"(got {f[0]:g} to {f[-1]:g})")
    zi = np.exp(-2j * np.pi * f * model.tick_s)
    b = model._blocks(zi)
    p = model.params
    nf = model.setpoint_filter(f)
    lv = b["Cv"] * b["Hv"] * nf * plant_x_per_icmd * b["D"] * b["Fv"] * model.feedback_filter(f)
    gvpx = b["Cv"] * b["Hv"] * nf * plant_x_per_icmd / (1.0 + lv)
    lp = p["kp"] * p["kpf"] * b["Hp"] * gvpx
    hv, hp = b["Hv"], b["Hp"]
    loops = {"speed": (lv, hv * lv / (1.0 + lv), hv / (1.0 + lv)),
             "position": (lp, hp * p["kp"] * hp * gvpx / (1.0 + lp), hp / (1.0 + lp))}
    if plant_i_per_icmd is not None:
        ti = b["Fi"] * plant_i_per_icmd
        li = ti / (1.0 - ti)
        loops["current"] = (li, ti, 1.0 / (1.0 + li))
    out = {}
    for name, (lo, cl, se) in loops.items():
        m = margins_from_open_loop(f, lo)
        m["bandwidth_hz"] = closed_loop_bandwidth_hz(f, cl)
        m["peak_sensitivity_db"] = float(20 * np.log10(np.max(np.abs(se))))
        out[name] = {"margins": m, "open": lo, "closed": cl, "sensitivity": se}
    return out


def margins_of(loop: ComplexArray, closed: ComplexArray, sens: ComplexArray, f: FloatArray) -> dict[str, Any]:
    m = margins_from_open_loop(f, loop)
    m["bandwidth_hz"] = closed_loop_bandwidth_hz(f, closed)
    m["peak_sensitivity_db"] = float(20 * np.log10(np.max(np.abs(sens))))
    return m


def progress_to_stderr(msg: str) -> None:
    sys.stderr.write(msg + "\n")
    sys.stderr.flush()
