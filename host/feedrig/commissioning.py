"""The commissioning objective: gains a drive can be given (``feedrig tune --objective commissioning``).

The paper's objective scores one step with the paper's fitness on rigs without limits. A
commissioning engineer asks other questions of a gain set, and this objective asks them of every
candidate, on every payload:

* tracking of steps at several amplitudes (default 1, 10 and 100 mm: small steps catch the limit
  cycles that friction and a large integral action make and a large step hides) and of profiled
  moves (trapezoids, the moves a machine really runs);
* hard constraints, each an option with a default from the literature (``CONSTRAINT_DOCS``):
  the peak measured current within the drive's limit, the inverter's voltage saturated at most a
  stated fraction of each test, gain margin, phase margin and peak sensitivity of the speed and
  position loops from the rig's linear model (issue 15's ``frf.LinearModel``) or a measured plant
  response, an absolute in-position window held to the end of each test, and no limit cycle
  (the peak-to-peak motion once in position below a stated size).

A candidate that violates a constraint is infeasible: its reason names the constraint, the
value, the limit and where (payload, move, loop); its fitness is below that of every feasible
candidate and falls with the size of the violation, so the optimiser is led towards the feasible
region (margin violations, found without running the rig, rank below faults, which rank below
time-domain violations). A feasible candidate scores ``1 / cost``, the cost being the sum over the
moves of (the time to be in position after the reference stops + IAE / |distance|), combined over
payloads as ``--combine`` says (worst: the largest cost).

docs/tuning.md ("The commissioning objective") gives each default and its source.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from feedrig.notches import (CASCADE_RATIO, NOTCH_MAX_DEPTH_DB, NOTCH_MIN_HEIGHT_DB, filter_params,
                             filters_response, place_notches)
from feedrig.optim import EvalResult, Gains

__all__ = [
    "OBJECTIVES", "PAPER_RIGS", "default_objective", "Constraints", "CONSTRAINT_DOCS", "Move", "default_moves",
    "parse_profile", "judge_move", "MarginModel", "check_margins", "binding_constraint", "CHANNELS",
    "DEFAULT_AMPLITUDES_M", "DEFAULT_PROFILE", "CURRENT_TOLERANCE",
    # the notch pieces (feedrig.notches), here beside auto_notches
    "CASCADE_RATIO", "NOTCH_MIN_HEIGHT_DB", "NOTCH_MAX_DEPTH_DB", "filters_response", "place_notches", "filter_params",
]

#: objectives of ``feedrig tune --objective``
OBJECTIVES: tuple[str, ...] = ("paper", "commissioning")
#: the rigs of the paper, where ``paper`` is the default objective (the reproduction)
PAPER_RIGS: tuple[str, ...] = ("paper-rigid", "paper-flexible")
#: the channels a commissioning trial records
CHANNELS: tuple[str, ...] = ("ref_m", "encoder_m", "i_meas_a", "u_cmd_v")
#: default step amplitudes [m]
DEFAULT_AMPLITUDES_M: tuple[float, ...] = (0.001, 0.01, 0.1)
#: default profiled move, a jerk-limited S-curve (the move a machine runs): distance [m], speed
#: limit [m/s], acceleration limit [m/s^2], jerk limit [m/s^3]
DEFAULT_PROFILE: tuple[float, ...] = (0.05, 0.2, 2.0, 100.0)
#: the peak current allowed over the drive's current command limit by default: the current
#: loop's own overshoot at the clamp and the sensor noise (realistic: 3 sigma = 60 mA of 20 A)
CURRENT_TOLERANCE = 0.05
#: fitness bands of infeasible candidates (every feasible candidate scores more than 0.01)
BAND_TIME_DOMAIN = 1e-3
BAND_FAULT = 1e-5
BAND_MARGINS = 1e-7


def default_objective(rig_name: str) -> str:
    """``paper`` on the paper's rigs (the reproduction, unchanged), ``commissioning`` elsewhere."""
    return "paper" if rig_name in PAPER_RIGS else "commissioning"


#: every constraint: (option, default as text, source) -- printed by docs and by ``result.json``
CONSTRAINT_DOCS: dict[str, tuple[str, str, str]] = {
    "peak_current": ("--peak-current-a", f"the rig's i_limit_a x {1 + CURRENT_TOLERANCE:g}",
                     "the drive's current command limit (its rating); 5 % for the current loop's overshoot "
                     "at the clamp and the sensor noise"),
    "voltage_saturation": ("--voltage-saturation-max", "0.35 of each test",
                           "a loop in voltage saturation is not the linear loop whose margins were checked "
                           "(Astrom & Hagglund, Advanced PID Control, 2006, ch. 3.5 windup); a 100 mm step on "
                           "a 170 V / 20 A drive needs the whole voltage during its acceleration"),
    "phase_margin": ("--phase-margin-deg", "45 deg",
                     "Kollmorgen WorkBench Performance Servo Tuner default target PM 45 deg, GM 8 dB; "
                     "Astrom & Murray, Feedback Systems, 2008, sec. 9.3 (30-60 deg)"),
    "gain_margin": ("--gain-margin-db", "8 dB", "Kollmorgen WorkBench PST default target GM 8 dB"),
    "peak_sensitivity": ("--peak-sensitivity-db", "6 dB (Ms = 2)",
                         "Aerotech's sensitivity-peak limit 6 dB; Astrom & Murray, Feedback Systems, sec. 12.2 "
                         "(Ms 1.2-2: GM >= Ms/(Ms - 1), PM >= 2 asin(1/(2 Ms)))"),
    "in_position": ("--in-position-um", "10 um, held for the last --hold-s 0.05 s of each test",
                    "SINUMERIK machine data MD36010 STOP_LIMIT_FINE (exact stop fine) default 0.01 mm"),
    "limit_cycle": ("--limit-cycle-um", "the in-position window (10 um peak to peak)",
                    "a steady-state oscillation below the window: the axis does not hunt in position "
                    "(stick-slip and integrator limit cycles show on small steps)"),
}


@dataclass(frozen=True)
class Constraints:
    """The hard constraints of the commissioning objective (inf / None: off)."""

    peak_current_a: float = math.inf
    voltage_saturation_max: float = 0.35
    phase_margin_min_deg: float = 45.0
    gain_margin_min_db: float = 8.0
    peak_sensitivity_max_db: float = 6.0
    in_position_m: float = 10e-6
    hold_s: float = 0.05
    limit_cycle_pp_m: float = 10e-6
    margin_loops: tuple[str, ...] = ("current", "speed", "position")
    #: the drive's current command clamp (i_limit_a; inf: none): the current slack is measured
    #: against the allowance above it (a large step always drives the command to the clamp)
    current_clamp_a: float = math.inf
    sources: Mapping[str, str] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        checks = (("peak_current_a", self.peak_current_a, 0.0, math.inf),
                  ("voltage_saturation_max", self.voltage_saturation_max, 0.0, 1.0),
                  ("phase_margin_min_deg", self.phase_margin_min_deg, 0.0, 90.0),
                  ("gain_margin_min_db", self.gain_margin_min_db, 0.0, 60.0),
                  ("peak_sensitivity_max_db", self.peak_sensitivity_max_db, 0.0, 60.0),
                  ("in_position_m", self.in_position_m, 0.0, 0.1),
                  ("hold_s", self.hold_s, 0.0, 10.0),
                  ("limit_cycle_pp_m", self.limit_cycle_pp_m, 0.0, 0.1))
        for name, v, lo, hi in checks:
            if math.isnan(v) or not (lo <= v <= hi) or (name in ("peak_current_a", "in_position_m", "hold_s",
                                                                  "limit_cycle_pp_m") and v <= 0.0):
                raise ValueError(f"{name} must be in ({lo:g}, {hi:g}] (got {v!r})")
        for loop in self.margin_loops:
            if loop not in ("current", "speed", "position"):
                raise ValueError(f"margin_loops: current, speed or position (got {loop!r})")

    @classmethod
    def for_rig(cls, drive: Mapping[str, float], **given: Any) -> Constraints:
        """The defaults with the rig's current limit; ``given`` (None: the default) overrides."""
        src: dict[str, str] = {}
        kw = {k: v for k, v in given.items() if v is not None}
        for k in kw:
            src[k] = "user"
        if "peak_current_a" not in kw:
            lim = drive.get("i_limit_a")
            if lim is not None and math.isfinite(float(lim)):
                kw["peak_current_a"] = float(lim) * (1.0 + CURRENT_TOLERANCE)
                kw["current_clamp_a"] = float(lim)
                src["peak_current_a"] = f"rig i_limit_a {float(lim):g} A x {1 + CURRENT_TOLERANCE:g}"
            else:
                src["peak_current_a"] = "off (the rig sets no current limit)"
        if "limit_cycle_pp_m" not in kw and "in_position_m" in kw:
            kw["limit_cycle_pp_m"] = kw["in_position_m"]
            src["limit_cycle_pp_m"] = "the in-position window"
        return replace(cls(**kw), sources=src)

    def as_dict(self) -> dict[str, Any]:
        return {"peak_current_a": self.peak_current_a, "voltage_saturation_max": self.voltage_saturation_max,
                "phase_margin_min_deg": self.phase_margin_min_deg, "gain_margin_min_db": self.gain_margin_min_db,
                "peak_sensitivity_max_db": self.peak_sensitivity_max_db, "in_position_um": self.in_position_m * 1e6,
                "hold_s": self.hold_s, "limit_cycle_pp_um": self.limit_cycle_pp_m * 1e6,
                "margin_loops": list(self.margin_loops), "current_clamp_a": self.current_clamp_a,
                "sources": dict(self.sources),
                "references": {k: {"option": o, "default": d, "source": s} for k, (o, d, s) in CONSTRAINT_DOCS.items()}}


# ---- the moves ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Move:
    """One test of the objective: a step or a profiled move (trapezoid)."""

    kind: str
    distance_m: float
    duration_s: float
    v_max_m_s: float = 0.0
    a_max_m_s2: float = 0.0
    j_max_m_s3: float = 0.0  #: an S-curve's jerk limit (scurve only)

    @property
    def label(self) -> str:
        mm = f"{self.distance_m * 1e3:g} mm"
        if self.kind == "step":
            return f"step {mm}"
        jerk = f", {self.j_max_m_s3:g} m/s^3" if self.kind == "scurve" else ""
        return f"{self.kind} {mm} at {self.v_max_m_s:g} m/s, {self.a_max_m_s2:g} m/s^2{jerk}"

    def test(self) -> Any:
        from feedrig.rig import SCurveTest, StepTest, TrapezoidTest

        if self.kind == "step":
            return StepTest(self.distance_m, self.duration_s)
        if self.kind == "scurve":
            return SCurveTest(self.distance_m, self.v_max_m_s, self.a_max_m_s2, self.j_max_m_s3, self.duration_s)
        return TrapezoidTest(self.distance_m, self.v_max_m_s, self.a_max_m_s2, self.duration_s)

    def profile_time_s(self) -> float:
        """When the reference reaches its end (0 for a step): the firmware's own profile time."""
        if self.kind == "step":
            return 0.0
        from feedrig import _native

        return float(_native.move_profile_s(self.kind, self.distance_m, self.v_max_m_s, self.a_max_m_s2,
                                            self.j_max_m_s3))

    def as_dict(self) -> dict[str, Any]:
        prof = {"v_max_m_s": self.v_max_m_s, "a_max_m_s2": self.a_max_m_s2} if self.kind != "step" else {}
        if self.kind == "scurve":
            prof["j_max_m_s3"] = self.j_max_m_s3
        return {"kind": self.kind, "distance_m": self.distance_m, "duration_s": self.duration_s, **prof,
                "label": self.label}


def step_duration_s(amplitude_m: float) -> float:
    """A step's test length: time to get there at the drive's limits and settle, and the hold."""
    return round(max(0.2, 0.15 + 3.0 * abs(amplitude_m)), 6)


def default_moves(amplitudes_m: Sequence[float] = DEFAULT_AMPLITUDES_M,
                  profiles: Sequence[tuple[float, ...]] = (DEFAULT_PROFILE,),
                  duration_s: float | None = None) -> tuple[Move, ...]:
    """The steps, then the profiled moves: (D, V, A) a trapezoid, (D, V, A, J) an S-curve."""
    moves = [Move("step", float(a), duration_s or step_duration_s(a)) for a in amplitudes_m]
    for prof in profiles:
        d, v, a = (float(x) for x in prof[:3])
        m = (Move("scurve", d, 1.0, v, a, float(prof[3])) if len(prof) == 4 else Move("trapezoid", d, 1.0, v, a))
        moves.append(replace(m, duration_s=duration_s or round(m.profile_time_s() + 0.15, 6)))
    return tuple(moves)


def parse_profile(text: str) -> tuple[float, ...]:
    """``DIST_M,V_MAX_M_S,A_MAX_M_S2`` (a trapezoid) or ``...,J_MAX_M_S3`` (an S-curve) -> the
    numbers; ValueError naming the field."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) not in (3, 4):
        raise ValueError(f"expected DIST_M,V_MAX_M_S,A_MAX_M_S2[,J_MAX_M_S3] (got {text!r})")
    out = []
    for name, p, hi in zip(("DIST_M", "V_MAX_M_S", "A_MAX_M_S2", "J_MAX_M_S3"), parts, (10.0, 100.0, 1e4, 1e8)):
        try:
            v = float(p)
        except ValueError:
            raise ValueError(f"{name}: expected a number (got {p!r})") from None
        if not math.isfinite(v) or v == 0.0 or abs(v) > hi or (name != "DIST_M" and v < 0.0):
            raise ValueError(f"{name}: must be a finite number in {'[-10, 10] m, not 0' if name == 'DIST_M' else f'(0, {hi:g}]'} "
                             f"(got {p!r})")
        out.append(v)
    return tuple(out)


# ---- judging one trace --------------------------------------------------------------------------


def judge_move(trace: Any, move: Move, c: Constraints, u_limit_v: float) -> dict[str, Any]:
    """What the objective measures on one move's trace, and the constraints it violates.

    ``in_position_s``: the time after the reference reached its end from which the encoder stays
    within the window of the target to the end of the test (None: not in position at the end, or
    not for ``hold_s``); ``limit_cycle_pp_m``: the encoder's peak-to-peak motion over the last
    ``hold_s``; ``voltage_saturation``: the fraction of the samples at the voltage limit."""
    t = np.asarray(trace.t_s, dtype=np.float64)
    r = np.asarray(trace["ref_m"], dtype=np.float64)
    y = np.asarray(trace["encoder_m"], dtype=np.float64)
    i = np.asarray(trace["i_meas_a"], dtype=np.float64)
    u = np.asarray(trace["u_cmd_v"], dtype=np.float64)
    target = float(move.distance_m)
    row: dict[str, Any] = {"move": move.label, "kind": move.kind, "distance_m": target}
    finite = bool(np.isfinite(y).all() and np.isfinite(i).all())
    if not finite or len(t) < 2:
        row.update(finite=False, violations=[{"constraint": "diverged", "value": None, "limit": None, "excess": 1.0}])
        return row
    e = r - y
    iae = float(np.sum(0.5 * (np.abs(e[1:]) + np.abs(e[:-1])) * np.diff(t)))
    peak_i = float(np.max(np.abs(i)))
    peak_u = float(np.max(np.abs(u)))
    sat = float(np.mean(np.abs(u) >= u_limit_v * (1.0 - 1e-9))) if math.isfinite(u_limit_v) else 0.0
    dev = np.abs(y - target)
    t_ref = move.profile_time_s()
    outside = dev > c.in_position_m
    t_end = float(t[-1])
    if outside[-1]:
        t_in = None
    else:
        idx = np.flatnonzero(outside)
        t_in = float(t[0]) if idx.size == 0 else float(t[int(idx[-1]) + 1])
    held = t_in is not None and t_end - t_in >= c.hold_s - 1e-12
    tail = t >= t_end - c.hold_s - 1e-12
    pp = float(np.max(y[tail]) - np.min(y[tail]))
    tail_dev = float(np.max(dev[tail]))
    in_pos = (max(0.0, t_in - t_ref) if t_in is not None else None) if held else None
    row.update(finite=True, iae_m_s=iae, peak_current_a=peak_i, peak_voltage_v=peak_u, voltage_saturation=sat,
               in_position_s=in_pos, in_position_reached=held, final_error_m=float(target - y[-1]),
               tail_max_error_m=tail_dev, limit_cycle_pp_m=pp,
               cost_s=(in_pos if in_pos is not None else (t_end - t_ref)) + iae / abs(target))
    v: list[dict[str, Any]] = []
    if peak_i > c.peak_current_a:
        v.append({"constraint": "peak_current", "value": peak_i, "limit": c.peak_current_a, "unit": "A",
                  "excess": peak_i / c.peak_current_a - 1.0})
    if sat > c.voltage_saturation_max:
        v.append({"constraint": "voltage_saturation", "value": sat, "limit": c.voltage_saturation_max, "unit": "",
                  "excess": (sat - c.voltage_saturation_max) / max(c.voltage_saturation_max, 0.01)})
    if not held:
        v.append({"constraint": "in_position", "value": tail_dev, "limit": c.in_position_m, "unit": "m",
                  "excess": max(tail_dev / c.in_position_m - 1.0, 0.01)})
    if pp > c.limit_cycle_pp_m:
        v.append({"constraint": "limit_cycle", "value": pp, "limit": c.limit_cycle_pp_m, "unit": "m",
                  "excess": pp / c.limit_cycle_pp_m - 1.0})
    row["violations"] = v
    row["slack"] = {
        "peak_current": _current_slack(peak_i, c),
        "voltage_saturation": (1.0 - sat / c.voltage_saturation_max) if c.voltage_saturation_max > 0 else None,
        "in_position": 1.0 - tail_dev / c.in_position_m,
        "limit_cycle": 1.0 - pp / c.limit_cycle_pp_m,
    }
    return row


def _current_slack(peak_a: float, c: Constraints) -> float | None:
    """1 - peak / limit; with a clamp below the limit, the part of the allowance above the clamp
    left (at most 1): a large step always reaches the clamp, which is not what binds."""
    if not math.isfinite(c.peak_current_a):
        return None
    if math.isfinite(c.current_clamp_a) and c.current_clamp_a < c.peak_current_a:
        return min(1.0, (c.peak_current_a - peak_a) / (c.peak_current_a - c.current_clamp_a))
    return 1.0 - peak_a / c.peak_current_a


def current_loop_ki_max(model: MarginModel, c: Constraints, ki_hi: float = 100.0,
                        ki_lo: float = 1.0) -> float | None:
    """The largest current-loop gain K_i whose current loop alone (a P loop: T_i at its longest,
    the integral only lowers the phase) meets the margin constraints on the model: the commissioning
    tune searches K_i up to 1.5 times it (the current loop depends on K_i and T_i only). None when
    no K_i in [ki_lo, ki_hi] does (the constraint then fails for every candidate, and says so)."""
    best = None
    for ki in np.geomspace(ki_lo, ki_hi, 60):
        m = model.margins(Gains(float(ki), 100.0, 100.0, 0.01, 50.0))["current"]
        v, _ = check_margins({"current": m}, replace(c, margin_loops=("current",)))
        if v:
            break
        best = float(ki)
    return best


def describe_violation(v: Mapping[str, Any], where: str) -> str:
    name = v["constraint"]
    if name == "diverged":
        return f"diverged ({where})"
    val, lim, unit = v["value"], v["limit"], v.get("unit", "")
    if unit == "m":
        return f"{name}: {val * 1e6:.4g} um > {lim * 1e6:.4g} um ({where})"
    if name == "voltage_saturation":
        return f"{name}: {100 * val:.3g} % of the test > {100 * lim:.3g} % ({where})"
    if name in ("phase_margin", "gain_margin"):
        return f"{name}: {val:.4g} {unit} < {lim:.4g} {unit} ({where})" if val is not None else \
            f"{name}: undefined ({where})"
    return f"{name}: {val:.4g} {unit} > {lim:.4g} {unit} ({where})"


# ---- margins ----------------------------------------------------------------------------------------


class MarginModel:
    """The margins of any gain set on one payload: the plant's response computed once (the model's
    exact ZOH matrices, or a measured plant response current command -> encoder position), the
    firmware's controller blocks per gain set (``frf.LinearModel``)."""

    def __init__(self, rig_path: str | Path, payload_kg: float | None,
                 plant_frf: tuple[np.ndarray, np.ndarray] | None = None, points: int = 2000,
                 filters: Sequence[Mapping[str, Any]] = ()) -> None:
        from feedrig import frf

        self.model = frf.LinearModel(rig_path, Gains(13.453, 0.005133, 261.67, 0.0012, 208.333), payload_kg,
                                     filter_params(filters) if filters else None)
        self.measured = plant_frf is not None
        if plant_frf is not None:
            self.f = np.asarray(plant_frf[0], dtype=np.float64)
            self.h = np.asarray(plant_frf[1], dtype=np.complex128)
            nyq = self.model.nyquist_hz()
            if not (self.f[0] > 0.0 and self.f[-1] < nyq):
                raise frf.FrfError(f"--plant-frf: frequencies must lie inside (0, {nyq:g}) Hz (got {self.f[0]:g} "
                                   f"to {self.f[-1]:g})")
            self.plant = None
        else:
            self.f = np.geomspace(0.1, self.model.nyquist_hz() * 0.999, points)
            self.plant = self.model.plant(self.f)

    def with_params(self, params: Mapping[str, float]) -> Any:
        m = object.__new__(type(self.model))
        m.__dict__.update(self.model.__dict__)
        m.params = {**self.model.params, **params}
        return m

    def margins(self, gains: Gains, params: Mapping[str, float] | None = None) -> dict[str, dict[str, Any]]:
        """Per loop: gain_margin_db, phase_margin_deg, crossovers, bandwidth_hz, peak_sensitivity_db."""
        from feedrig import frf

        m = self.with_params({**(params or {}), **gains.as_dict()})
        out: dict[str, dict[str, Any]] = {}
        if self.measured:
            pm = frf.plant_margins(m, self.f, self.h)
            return {k: v["margins"] for k, v in pm.items()}
        r = m.responses(self.f, plant=self.plant)
        for loop in ("current", "speed", "position"):
            out[loop] = grid_margins(self.f, r[f"{loop}.open"], r[f"{loop}.closed"], r[f"{loop}.sensitivity"])
        return out


def grid_margins(f: np.ndarray, loop: np.ndarray, closed: np.ndarray, sens: np.ndarray) -> dict[str, Any]:
    """The margins as ``frf.margins_from_open_loop`` chooses them (gain margin closest to 0 dB among
    the phase crossings, phase margin smallest in magnitude among the gain crossings), the
    crossings interpolated linearly in log f between the two grid points around them (the
    optimiser's fast path, about 1 ms on 1200 points; the verification uses the exact model)."""
    lf = np.log(f)
    mag_db = 20.0 * np.log10(np.abs(loop))
    ph = np.unwrap(np.angle(loop))
    out: dict[str, Any] = {"gain_margin_db": None, "phase_margin_deg": None, "gain_crossover_hz": None,
                           "phase_crossover_hz": None}
    ic = np.flatnonzero(np.diff(np.sign(mag_db)) != 0)
    if ic.size:
        w = mag_db[ic] / (mag_db[ic] - mag_db[ic + 1])
        phc = ph[ic] + w * (ph[ic + 1] - ph[ic])
        pms = np.remainder(np.degrees(phc), 360.0) - 180.0
        k = int(np.argmin(np.abs(pms)))
        out["phase_margin_deg"] = float(pms[k])
        out["gain_crossover_hz"] = float(np.exp(lf[ic[k]] + w[k] * (lf[ic[k] + 1] - lf[ic[k]])))
    g = np.angle(-loop)
    ip = np.flatnonzero((np.diff(np.sign(g)) != 0) & (np.abs(g[:-1]) < 0.5) & (np.abs(g[1:]) < 0.5))
    if ip.size:
        w = g[ip] / (g[ip] - g[ip + 1])
        gm = -(mag_db[ip] + w * (mag_db[ip + 1] - mag_db[ip]))
        k = int(np.argmin(np.abs(gm)))
        out["gain_margin_db"] = float(gm[k])
        out["phase_crossover_hz"] = float(np.exp(lf[ip[k]] + w[k] * (lf[ip[k] + 1] - lf[ip[k]])))
    tc = np.abs(closed) - 1.0 / math.sqrt(2.0)
    below = np.flatnonzero(tc < 0.0)
    out["bandwidth_hz"] = None
    if below.size and below[0] > 0:
        i = int(below[0]) - 1
        w = tc[i] / (tc[i] - tc[i + 1])
        out["bandwidth_hz"] = float(np.exp(lf[i] + w * (lf[i + 1] - lf[i])))
    out["peak_sensitivity_db"] = float(20.0 * np.log10(np.max(np.abs(sens))))
    return out


def check_margins(margins: Mapping[str, Mapping[str, Any]], c: Constraints) -> tuple[list[dict[str, Any]],
                                                                                     dict[str, float | None]]:
    """(violations, slack by constraint) of the loops ``c.margin_loops``; a loop without a gain
    crossover has no phase margin to miss, one without a phase crossover an infinite gain margin."""
    v: list[dict[str, Any]] = []
    slack: dict[str, float | None] = {"phase_margin": None, "gain_margin": None, "peak_sensitivity": None}

    def upd(key: str, s: float) -> None:
        cur = slack[key]
        slack[key] = s if cur is None else min(cur, s)

    for loop in c.margin_loops:
        m = margins.get(loop)
        if m is None:
            continue
        pm, gm, ms = m.get("phase_margin_deg"), m.get("gain_margin_db"), m.get("peak_sensitivity_db")
        if pm is not None:
            upd("phase_margin", (pm - c.phase_margin_min_deg) / c.phase_margin_min_deg)
            if pm < c.phase_margin_min_deg:
                v.append({"constraint": "phase_margin", "value": pm, "limit": c.phase_margin_min_deg, "unit": "deg",
                          "loop": loop, "excess": (c.phase_margin_min_deg - pm) / c.phase_margin_min_deg})
        if gm is not None:
            upd("gain_margin", (gm - c.gain_margin_min_db) / max(c.gain_margin_min_db, 1.0))
            if gm < c.gain_margin_min_db:
                v.append({"constraint": "gain_margin", "value": gm, "limit": c.gain_margin_min_db, "unit": "dB",
                          "loop": loop, "excess": (c.gain_margin_min_db - gm) / max(c.gain_margin_min_db, 1.0)})
        if ms is not None:
            upd("peak_sensitivity", (c.peak_sensitivity_max_db - ms) / max(c.peak_sensitivity_max_db, 1.0))
            if ms > c.peak_sensitivity_max_db:
                v.append({"constraint": "peak_sensitivity", "value": ms, "limit": c.peak_sensitivity_max_db,
                          "unit": "dB", "loop": loop,
                          "excess": (ms - c.peak_sensitivity_max_db) / max(c.peak_sensitivity_max_db, 1.0)})
    return v, slack


def slack_by_constraint(loads: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Each constraint's least slack (1 - value / limit, or the margin over its limit relative to
    it) over every payload, move and loop, and where."""
    out: dict[str, dict[str, Any]] = {}

    def put(name: str, s: float | None, p: float, where: str) -> None:
        if s is not None and (name not in out or s < out[name]["slack"]):
            out[name] = {"constraint": name, "slack": s, "payload_kg": p, "where": where}

    for lr in loads:
        p = lr["payload_kg"]
        for name, s in (lr.get("margin_slack") or {}).items():
            put(name, s, p, "margins")
        for mv in lr.get("moves", []):
            for name, s in (mv.get("slack") or {}).items():
                put(name, s, p, mv["move"])
    return out


def binding_constraint(loads: Sequence[Mapping[str, Any]]) -> dict[str, Any] | None:
    """The constraint with the least slack (relative to its limit) over every payload, move and
    loop of a feasible result: what stops the tune from going further."""
    best: dict[str, Any] | None = None
    for lr in loads:
        p = lr["payload_kg"]
        for name, s in (lr.get("margin_slack") or {}).items():
            if s is not None and (best is None or s < best["slack"]):
                best = {"constraint": name, "slack": s, "payload_kg": p, "where": "margins"}
        for mv in lr.get("moves", []):
            for name, s in (mv.get("slack") or {}).items():
                if s is not None and (best is None or s < best["slack"]):
                    best = {"constraint": name, "slack": s, "payload_kg": p, "where": mv["move"]}
    return best


# ---- one candidate on one process's rigs ----------------------------------------------------------


class CommissioningRigSet:
    """The rigs of one process for the commissioning objective (one per payload, the envelope
    set), and the margin models; ``evaluate`` scores a gain set (the drive parameters of its
    extra genes and of the placed filters included)."""

    def __init__(self, spec: Any) -> None:
        from feedrig.rig import open_rig

        self.spec = spec
        cfg = spec.commissioning
        self.cfg = cfg
        self.rigs: list[Any] = []
        self.runs = 0
        self.link_retries = 0
        try:
            for p in spec.payloads:
                rig = open_rig(spec.rig, link=spec.link, seed=spec.seed, payload_kg=p, channels=CHANNELS,
                               **dict(spec.link_options))
                self.rigs.append(rig)
                rig.set_params({**spec.envelope.params(), **dict(cfg.fixed_params)})
        except BaseException:
            self.close()
            raise
        self.payloads_kg = [float(r.info["payload_kg"]) for r in self.rigs]
        self.u_limit_v = [float(r.params().get("u_limit_v", math.inf)) for r in self.rigs]
        plant = cfg.plant_frf
        self.margin_models = [MarginModel(spec.rig, p, plant, filters=[dict(x) for x in cfg.filters])
                              for p in spec.payloads]

    def close(self) -> None:
        for r in self.rigs:
            r.close()
        self.rigs = []

    def _run(self, rig: Any, move: Move) -> tuple[Any, list[str]]:
        from feedrig.rig import LinkError, TraceError
        from feedrig.rigset import TRANSPORT_FAULTS, run_not_transport_faulted

        self.runs += 1
        test = move.test()
        try:
            try:
                tr = run_not_transport_faulted(rig, test, CHANNELS)
            except LinkError:
                self.link_retries += 1
                self.runs += 1
                tr = run_not_transport_faulted(rig, test, CHANNELS)
        except TraceError:
            st = rig.status()
            if not st["faults"] or set(st["faults"]) <= TRANSPORT_FAULTS:
                raise
            return None, list(st["faults"])
        return tr, list(tr.faults)

    def evaluate(self, gains: Gains, *, traces: list[Any] | None = None, full: bool = False) -> EvalResult:
        """The candidate's result. ``full``: run every move on every payload even after a margin
        violation or a fault (a report of everything, for the summary's before and after)."""
        from feedrig.rig import ParamRefused

        c = self.cfg.constraints
        extra = self.cfg.params_of(gains)
        n = len(self.rigs)
        loads: list[dict[str, Any]] = []
        # 1. the margins of every payload (no rig run)
        mviol: list[tuple[str, dict[str, Any]]] = []
        for p, mm in zip(self.payloads_kg, self.margin_models):
            margins = mm.margins(gains, extra)
            v, slack = check_margins(margins, c)
            loads.append({"payload_kg": p, "margins": margins, "margin_slack": slack, "moves": []})
            mviol += [(f"{x['loop']} loop" + (f", {p:g} kg" if n > 1 else ""), x) for x in v]
        base = {"objective": "commissioning", "combine": self.spec.combine, "loads": loads}
        first: tuple[float, str] | None = None  # full: the result of the first failure
        if mviol:
            excess = math.fsum(x["excess"] for _, x in mviol)
            first = (BAND_MARGINS / (1.0 + excess), describe_violation(mviol[0][1], mviol[0][0]))
        if mviol and not full:
            excess = math.fsum(x["excess"] for _, x in mviol)
            return EvalResult(BAND_MARGINS / (1.0 + excess), base, describe_violation(mviol[0][1], mviol[0][0]))
        # 2. every move on every payload
        tviol: list[tuple[str, dict[str, Any]]] = []
        costs: list[float] = []
        for rig, p, ul, lr in zip(self.rigs, self.payloads_kg, self.u_limit_v, loads):
            try:
                rig.set_gains(gains)
                if extra:
                    rig.set_params(extra)
            except ParamRefused as e:
                return EvalResult(0.0, {**base, "refused_param": e.param}, f"refused: {e.reason}")
            cost = 0.0
            for mv in self.cfg.moves:
                tr, faults = self._run(rig, mv)
                where = mv.label + (f", {p:g} kg" if n > 1 else "")
                if traces is not None:
                    traces.append((p, mv, tr))
                if faults:
                    lr["moves"].append({"move": mv.label, "kind": mv.kind, "faults": faults})
                    if first is None:
                        first = (BAND_FAULT / (1.0 + len(tviol)), f"fault: {faults[0]} ({where})")
                    if not full:
                        return EvalResult(first[0], base, first[1])
                    continue
                row = judge_move(tr, mv, c, ul)
                lr["moves"].append(row)
                if not row["finite"]:
                    if first is None:
                        first = (BAND_FAULT / (1.0 + len(tviol)), f"diverged ({where})")
                    if not full:
                        return EvalResult(first[0], base, first[1])
                    continue
                tviol += [(where, x) for x in row["violations"]]
                cost += float(row["cost_s"])
            lr["cost_s"] = cost
            lr["fitness"] = 1.0 / max(cost, 1e-12)
            costs.append(cost)
        if first is not None:
            return EvalResult(first[0], base, first[1])
        if tviol:
            excess = math.fsum(min(x["excess"], 100.0) for _, x in tviol)
            return EvalResult(BAND_TIME_DOMAIN / (1.0 + excess), base, describe_violation(tviol[0][1], tviol[0][0]))
        cost = max(costs) if self.spec.combine == "worst" else math.fsum(costs) / len(costs)
        base["cost_s"] = cost
        base["binding"] = binding_constraint(loads)
        base["slack"] = slack_by_constraint(loads)
        if n > 1:
            base["worst_payload_kg"] = self.payloads_kg[int(np.argmax(costs))]
        return EvalResult(1.0 / max(cost, 1e-12), base, "")

    def traces(self, gains: Gains, channels: Sequence[str] = CHANNELS) -> list[Any]:
        """Every payload's and move's trace (``LoadTrace``, ``payload_kg`` and the move's row as
        its report, ``report["move"]`` its label), for the plots and the CSVs; run in full."""
        from feedrig.rigset import LoadTrace

        got: list[Any] = []
        res = self.evaluate(gains, traces=got, full=True)
        self.last_full = res
        rows = {(lr["payload_kg"], m["move"]): m for lr in res.metrics.get("loads", []) for m in lr["moves"]}
        return [LoadTrace(p, tr, {"payload_kg": p, **rows.get((p, mv.label), {"move": mv.label})})
                for p, mv, tr in got]


@dataclass(frozen=True)
class CommissioningConfig:
    """What a commissioning tune runs and checks (picklable: it goes to the worker processes)."""

    moves: tuple[Move, ...]
    constraints: Constraints
    plant_frf: tuple[Any, Any] | None = None
    plant_frf_path: str | None = None
    fixed_params: tuple[tuple[str, float], ...] = ()  #: drive parameters set once (placed filters)
    gene_params: tuple[str, ...] = ()  #: extra genes that are drive parameters (feedforward)
    notes: tuple[tuple[str, Any], ...] = ()  #: how the search space and the filters were chosen
    filters: tuple[Any, ...] = ()  #: the placed current-setpoint filters (place_notches), in the margin models

    def params_of(self, gains: Gains) -> dict[str, float]:
        """The drive parameters a candidate sets besides the five gains."""
        return {k: float(getattr(gains, k, 0.0)) for k in self.gene_params}

    def as_dict(self) -> dict[str, Any]:
        return {"moves": [m.as_dict() for m in self.moves], "constraints": self.constraints.as_dict(),
                "plant_frf": self.plant_frf_path, "fixed_params": dict(self.fixed_params),
                "gene_params": list(self.gene_params), "filters": [dict(x) for x in self.filters],
                **dict(self.notes)}


# ---- notch placement (the pieces: feedrig.notches) -----------------------------------------------


def auto_notches(rig_path: str | Path, payload_kg: float | None, c: Constraints, ki_max: float | None,
                 plant_frf: tuple[np.ndarray, np.ndarray] | None = None, max_notches: int = 2) -> dict[str, Any]:
    """Where the notches go on this axis: the plant response (measured, or the model's current command to
    encoder position and current) and the speed loop's reach (the current loop's crossover at the largest
    K_i the margins allow, divided by CASCADE_RATIO)."""
    mm = MarginModel(rig_path, payload_kg, plant_frf)
    ki = ki_max if ki_max is not None else 13.453
    # the current loop's crossover from the model (a measured plant holds the current loop inside)
    model = mm if not mm.measured else MarginModel(rig_path, payload_kg)
    m = model.margins(Gains(ki, 100.0, 100.0, 0.01, 50.0))["current"]
    wc = m.get("gain_crossover_hz") or 1000.0
    above = wc / CASCADE_RATIO
    if mm.measured:
        f, x, i = mm.f, mm.h, None
        source = "measured plant response"
    else:
        r = mm.with_params({"ki": ki, "ti_s": 100.0}).responses(mm.f, plant=mm.plant)
        sel = mm.f >= 1.0
        f, x, i = mm.f[sel], r["plant.encoder_m_per_a"][sel], r["plant.current_a_per_a"][sel]
        source = "the model's plant response"
    placed = place_notches(f, x, i, above_hz=above, max_notches=max_notches, nyquist_hz=mm.model.nyquist_hz())
    return {"source": source, "speed_loop_reach_hz": above, "current_crossover_hz": wc, "filters": placed}


# ---- the search space around the drive's start gains ------------------------------------------------

#: the commissioning search spans this factor either side of the drive's start gain (K_i, K_v, K_p,
#: logarithmic) and from 1/10 to 100 times its start integration time (T_i, T_v)
GAIN_SPAN = 10.0


def start_gains(rig_path: str | Path, payload_kg: float | None = None) -> tuple[Gains, float]:
    """The gains the drive starts with on this rig (the firmware defaults under the rig file's
    [drive] values: a commissioning start) and the rigid-body m / K_F [A per m/s^2] of the model
    (the acceleration feedforward that cancels the inertia), from the accelerance at 20 Hz."""
    from feedrig import _native, frf

    d = dict(_native.plant_model(str(rig_path), payload_kg)["params"])
    g = Gains(d["ki"], d["ti_s"], d["kv"], d["tv_s"], d["kp"])
    f = np.array([20.0])
    r = frf.LinearModel(rig_path, g, payload_kg).responses(f)
    acc = abs(r["plant.encoder_m_per_a"][0] / r["plant.current_a_per_a"][0]) * (2 * math.pi * 20.0) ** 2
    return g, 1.0 / acc


def space_around(start: Gains, m_per_kf: float, ff: bool) -> dict[str, Any]:
    """GeneRanges of the commissioning search: K_i, K_v, K_p from start/GAIN_SPAN to start x GAIN_SPAN,
    T_i, T_v from start/10 to start x 100 (at most the table's 100 s), all logarithmic; with the
    feedforward, kvff 0 to 1.2 and kaff 0 to twice m / K_F (the inertia's feedforward at the
    heaviest payload and a factor 2)."""
    from feedrig.optim import GeneRange

    out: dict[str, Any] = {}
    for n in ("ki", "kv", "kp"):
        v = float(getattr(start, n))
        out[n] = GeneRange(v / GAIN_SPAN, v * GAIN_SPAN, log=True)
    for n in ("ti_s", "tv_s"):
        v = float(getattr(start, n))
        out[n] = GeneRange(v / 10.0, min(v * 100.0, 100.0), log=True)
    if ff:
        out["kvff"] = GeneRange(0.0, 1.2)
        out["kaff_a_per_m_s2"] = GeneRange(0.0, 2.0 * m_per_kf)
    return out
