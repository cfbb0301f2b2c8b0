"""The rigs of one evaluating process: the safety envelope every trial runs in, the
picklable description of the rigs (:class:`RigSpec`), and :class:`RigSet`, which opens them
(one per payload) and scores a gain set by its step test on each. Below the tuner
(:mod:`feedrig.tuning`) and the commissioning objective (:mod:`feedrig.commissioning`), which
both build on it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from feedrig.metrics import step_metrics
from feedrig.optim import EvalResult, Gains
from feedrig.plugins import Objective, objective_fitness
from feedrig.rig import LinkError, ParamRefused, Rig, StepTest, Trace, TraceError, open_rig

__all__ = ["COMBINES", "FITNESS_CHANNELS", "DEFAULT_MARGIN_M", "OVERCURRENT_OVER_LIMIT", "HISTORY_METRICS",
           "STEP_METRIC_KEYS", "metric_fields", "score_feasible", "row_step_metrics", "rescore",
           "SafetyEnvelope", "resolve_envelope", "RigSpec", "LoadTrace", "TRANSPORT_FAULTS",
           "run_not_transport_faulted", "reason_with_load", "RigSet"]

#: how the payloads of a robust run are combined
COMBINES: tuple[str, ...] = ("worst", "mean")
#: the channels a trial records: what the fitness and the history need
FITNESS_CHANNELS: tuple[str, ...] = ("ref_m", "encoder_m", "i_meas_a")
#: default margin of the travel window around the move, and of the
#: following-error trip over the step amplitude [m]
DEFAULT_MARGIN_M = 0.05
#: default over-current trip as a multiple of the rig's current command limit
OVERCURRENT_OVER_LIMIT = 1.5

#: every key of :func:`feedrig.metrics.step_metrics`, in its order
STEP_METRIC_KEYS: tuple[str, ...] = (
    "step_start_s", "amplitude_m", "test_length_s", "finite", "faulted", "peak_current_a", "settling_time_s",
    "settling_time_5pct_s", "settled", "settled_5pct", "overshoot_pct", "rise_time_s", "rise_reached", "iae",
    "itae", "iso", "steady_state_error_m", "fitness",
)

#: metrics of a trial kept in the history (besides fitness and reason): every metric of
#: step_metrics, its ``fitness`` (the paper's Eq. 5) as ``step_fitness`` -- the row's
#: ``fitness`` is the run's objective's score (the same number for the paper objective) --
#: so that a run can be re-scored (:func:`rescore`)
HISTORY_METRICS: tuple[str, ...] = (
    "iae", "iso", "settling_time_s", "settled", "overshoot_pct", "rise_time_s",
    "steady_state_error_m", "peak_current_a",
    *(k for k in STEP_METRIC_KEYS if k not in ("iae", "iso", "settling_time_s", "settled", "overshoot_pct",
                                                 "rise_time_s", "steady_state_error_m", "peak_current_a",
                                                 "fitness")),
    "step_fitness",
)


def metric_fields(m: Mapping[str, Any]) -> dict[str, Any]:
    """The HISTORY_METRICS of a trial's step metrics ``m`` (``step_fitness`` = ``m["fitness"]``)."""
    out = {k: m[k] for k in HISTORY_METRICS if k != "step_fitness"}
    out["step_fitness"] = m["fitness"]
    return out


def score_feasible(row: dict[str, Any], m: Mapping[str, Any], objective: Objective | None) -> None:
    """Fill ``row`` (a payload's row) for a run that did not fault: ``reason`` "" or
    "diverged" (non-finite samples), ``fitness`` the objective's score of ``m`` (the paper's
    fitness without one; 0 when diverged), then every metric (:func:`metric_fields`)."""
    reason = "" if m["finite"] else "diverged"
    if reason:
        f = 0.0
    elif objective is None:
        f = float(m["fitness"])
    else:
        f = objective_fitness(objective, m)
    row.update(fitness=f, reason=reason)
    row.update(metric_fields(m))


def row_step_metrics(row: Mapping[str, Any]) -> dict[str, Any]:
    """The step metrics dict of a history row (a payload's row of ``EvalResult.metrics["loads"]``,
    as history.json keeps it): what the objective was given, every key of step_metrics."""
    missing = [k for k in HISTORY_METRICS if k not in row]
    if missing:
        raise ValueError(f"the row keeps no {', '.join(missing)} (a run recorded before every metric was kept, "
                         "or a trial with no trace)")
    out = {k: row[k] for k in STEP_METRIC_KEYS if k != "fitness"}
    out["fitness"] = row["step_fitness"]
    return {k: out[k] for k in STEP_METRIC_KEYS}


def rescore(metrics: Mapping[str, Any], objective: Objective) -> float:
    """The fitness ``objective`` gives an evaluation already run (``EvalResult.metrics`` or an
    evaluation's ``metrics`` in history.json): 0 when a payload was infeasible (faulted, refused,
    diverged), else each payload's score combined as the run combined them (worst: min, mean)."""
    rows = list(metrics.get("loads", []))
    if "refused_param" in metrics or not rows or any(r.get("reason") for r in rows):
        return 0.0
    fs = [objective_fitness(objective, row_step_metrics(r)) for r in rows]
    return min(fs) if metrics.get("combine", "worst") == "worst" else math.fsum(fs) / len(fs)


# ---- the safety envelope ----------------------------------------------------------------


@dataclass(frozen=True)
class SafetyEnvelope:
    """The limits every trial runs in, as firmware parameters.

    ``travel_min_m``/``travel_max_m``: the travel window (the move starts at
    0 m); ``overcurrent_a``: the over-current trip on |i| (inf: off);
    ``following_error_m``: the following-error trip on |r - x| (inf: off).
    ``sources`` says where each came from: ``"user"``, ``"rig"`` or ``"default"``.
    """

    travel_min_m: float
    travel_max_m: float
    overcurrent_a: float
    following_error_m: float
    sources: Mapping[str, str] = field(default_factory=dict, compare=False)

    def params(self) -> dict[str, float]:
        """The firmware parameters to push (``Rig.set_params``)."""
        return {"travel_min_m": self.travel_min_m, "travel_max_m": self.travel_max_m,
                "overcurrent_a": self.overcurrent_a, "following_error_m": self.following_error_m}

    def as_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = dict(self.params())
        d["sources"] = dict(self.sources)
        return d


def resolve_envelope(
    rig_drive: Mapping[str, float] | Iterable[tuple[str, float]],
    amplitude_m: float,
    *,
    travel_m: tuple[float, float] | None = None,
    current_limit_a: float | None = None,
    following_error_m: float | None = None,
    margin_m: float = DEFAULT_MARGIN_M,
) -> SafetyEnvelope:
    """The envelope of a tuning run: what the user gives, else what the rig
    file's ``[drive]`` sets, else the defaults:

    * travel window ``[min(0, A) - margin, max(0, A) + margin]`` (the start 0 m
      and the target A with ``margin_m`` = 5 cm either side);
    * over-current trip ``1.5 * i_limit_a`` when the rig limits the current
      command, else off (the ideal paper rigs: the Table 3 gains draw 5-15 kA
      peaks there, physically meaningless but part of the paper's model);
    * following-error trip ``|A| + margin`` (a step starts with an error of
      |A|, so the trip must exceed it).

    Raises ValueError for a window that does not contain the start and the
    target, a non-positive current limit, or a following-error trip at or below |A|.
    """
    drive = dict(rig_drive.items() if isinstance(rig_drive, Mapping) else rig_drive)
    a = float(amplitude_m)
    src: dict[str, str] = {}

    def from_rig(name: str) -> float | None:
        v = drive.get(name)
        return float(v) if v is not None and math.isfinite(float(v)) else None

    if travel_m is not None:
        lo, hi = float(travel_m[0]), float(travel_m[1])
        src["travel"] = "user"
    else:
        rlo, rhi = from_rig("travel_min_m"), from_rig("travel_max_m")
        lo = rlo if rlo is not None else min(0.0, a) - margin_m
        hi = rhi if rhi is not None else max(0.0, a) + margin_m
        src["travel"] = "rig" if (rlo is not None or rhi is not None) else "default"
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"travel window: need finite MIN < MAX (got {lo:g}, {hi:g})")
    if not (lo < min(0.0, a) and max(0.0, a) < hi):
        raise ValueError(f"travel window [{lo:g}, {hi:g}] m must contain the start 0 m and the target "
                         f"{a:g} m with room to spare")
    if current_limit_a is not None:
        oc = float(current_limit_a)
        src["overcurrent"] = "user"
    elif from_rig("overcurrent_a") is not None:
        oc = float(drive["overcurrent_a"])
        src["overcurrent"] = "rig"
    elif from_rig("i_limit_a") is not None:
        oc = OVERCURRENT_OVER_LIMIT * float(drive["i_limit_a"])
        src["overcurrent"] = "rig i_limit_a x 1.5"
    else:
        oc = math.inf
        src["overcurrent"] = "off (the rig sets no current limit)"
    if not (oc > 0.0) or math.isnan(oc):
        raise ValueError(f"current limit must be > 0 A (got {oc:g})")
    if following_error_m is not None:
        fe = float(following_error_m)
        src["following_error"] = "user"
    elif from_rig("following_error_m") is not None:
        fe = float(drive["following_error_m"])
        src["following_error"] = "rig"
    else:
        fe = abs(a) + margin_m
        src["following_error"] = "default"
    if math.isnan(fe) or not fe > abs(a):
        raise ValueError(f"following-error limit must exceed the step amplitude {abs(a):g} m "
                         f"(a step starts with that error; got {fe:g})")
    return SafetyEnvelope(lo, hi, oc, fe, src)


# ---- one process's rigs ----------------------------------------------------------------


@dataclass(frozen=True)
class RigSpec:
    """Everything a process needs to open its rigs (picklable)."""

    rig: str
    link: str
    payloads: tuple[float | None, ...]
    seed: int
    amplitude_m: float
    duration_s: float
    combine: str
    envelope: SafetyEnvelope
    channels: tuple[str, ...]
    link_options: tuple[tuple[str, Any], ...] = ()
    #: None: the paper's objective; else the commissioning objective's moves and constraints
    commissioning: Any = None
    #: a user objective (step metrics -> fitness, feedrig.plugins); None: the paper's fitness
    objective: Any = None


@dataclass
class LoadTrace:
    """A gain set's step test on one payload, with all its channels (for plots)."""

    payload_kg: float
    trace: Trace | None  # None when the run faulted and the link could not read the capture back
    report: dict[str, Any]


#: drive faults that say the transport failed (a sample late, missing or out of
#: sequence; the plant node lost), not the gains: never scored as infeasible
TRANSPORT_FAULTS = frozenset({"watchdog", "tick_sequence", "external"})


def run_not_transport_faulted(rig: Rig, test: StepTest, channels: Sequence[str]) -> Trace:
    """rig.run, with a run that only a transport fault ended raised as LinkError: a score
    must depend on the gains alone, not on how late a message was on a loaded machine."""
    tr = rig.run(test, channels=channels, stop_on_fault=True)
    if tr.faults and set(tr.faults) <= TRANSPORT_FAULTS:
        raise LinkError(f"{rig.link.name}: the run ended on a transport fault ({', '.join(tr.faults)}), "
                        "not on the gains")
    return tr


def reason_with_load(reason: str, payload_kg: float, n_loads: int) -> str:
    return reason if n_loads == 1 else f"{reason} ({payload_kg:g} kg)"


class RigSet:
    """The rigs of one process (one per payload), opened once, with the envelope set."""

    def __init__(self, spec: RigSpec) -> None:
        self.spec = spec
        self.test = StepTest(spec.amplitude_m, spec.duration_s)
        self.rigs: list[Rig] = []
        self.runs = 0
        self.link_retries = 0
        try:
            for p in spec.payloads:
                rig = open_rig(spec.rig, link=spec.link, seed=spec.seed, payload_kg=p,
                               channels=spec.channels, **dict(spec.link_options))
                self.rigs.append(rig)
                rig.set_params(spec.envelope.params())
        except BaseException:
            self.close()
            raise
        self.payloads_kg = [float(r.info["payload_kg"]) for r in self.rigs]

    def close(self) -> None:
        for r in self.rigs:
            r.close()
        self.rigs = []

    def _run(self, rig: Rig, channels: Sequence[str]) -> tuple[Trace | None, list[str], dict[str, Any]]:
        """Run the step; (trace or None, faults, status after a fault)."""
        self.runs += 1
        try:
            try:
                tr = run_not_transport_faulted(rig, self.test, channels)
            except LinkError:
                # a transient transport failure (a lost message or a late tick
                # over a split link, e.g. on a loaded machine): the test starts
                # from rest again, so one re-run gives the same result; a
                # second failure is the link's and raises
                self.link_retries += 1
                self.runs += 1
                tr = run_not_transport_faulted(rig, self.test, channels)
        except TraceError:
            # a faulted run whose capture the link cannot read back: the
            # drive's status says what happened
            st = rig.status()
            if not st["faults"]:
                raise
            if set(st["faults"]) <= TRANSPORT_FAULTS:
                raise LinkError(f"{rig.link.name}: a run ended on a transport fault ({', '.join(st['faults'])}) "
                                "twice or could not be read back") from None
            return None, list(st["faults"]), st
        if tr.faults:
            return tr, list(tr.faults), rig.status()
        return tr, [], {}

    def _score_load(self, rig: Rig, payload_kg: float, channels: Sequence[str]) -> tuple[dict[str, Any], Trace | None]:
        tr, faults, st = self._run(rig, channels)
        row: dict[str, Any] = {"payload_kg": payload_kg}
        if faults:
            first = st.get("first_fault") or faults[0]
            row.update(fitness=0.0, reason=f"fault: {first}", faults=faults,
                       fault_time_s=float(st["tick"]) * rig.tick_s if "tick" in st else None)
            if tr is not None and tr.n_samples >= 2:
                m = step_metrics(tr.t_s, tr["ref_m"], tr["encoder_m"], tr.channels.get("i_meas_a"),
                                 step_start_s=0.0, amplitude_m=self.spec.amplitude_m, faulted=True)
                row.update(metric_fields(m))
            return row, tr
        assert tr is not None
        m = step_metrics(tr.t_s, tr["ref_m"], tr["encoder_m"], tr.channels.get("i_meas_a"),
                         step_start_s=0.0, amplitude_m=self.spec.amplitude_m)
        score_feasible(row, m, self.spec.objective)
        return row, tr

    def evaluate(self, gains: Gains) -> EvalResult:
        """Score one gain set on every payload and combine."""
        n = len(self.rigs)
        rows: list[dict[str, Any]] = []
        for rig, p in zip(self.rigs, self.payloads_kg):
            try:
                rig.set_gains(gains)
            except ParamRefused as e:
                return EvalResult(0.0, {"combine": self.spec.combine, "loads": rows,
                                        "refused_param": e.param}, f"refused: {e.reason}")
            row, _ = self._score_load(rig, p, self.spec.channels)
            rows.append(row)
            if row["reason"]:
                # infeasible on one payload: infeasible (worst and mean); the
                # remaining payloads are not run
                return EvalResult(0.0, {"combine": self.spec.combine, "loads": rows},
                                  reason_with_load(row["reason"], p, n))
        fs = [float(r["fitness"]) for r in rows]
        f = min(fs) if self.spec.combine == "worst" else math.fsum(fs) / len(fs)
        metrics: dict[str, Any] = {"combine": self.spec.combine, "loads": rows}
        if n > 1:
            metrics["worst_payload_kg"] = self.payloads_kg[int(np.argmin(fs))]
        return EvalResult(f, metrics, "")

    def traces(self, gains: Gains, channels: Sequence[str]) -> list[LoadTrace]:
        """Every payload's trace with ``channels`` (the plots' before/after)."""
        out: list[LoadTrace] = []
        for rig, p in zip(self.rigs, self.payloads_kg):
            try:
                rig.set_gains(gains)
            except ParamRefused as e:
                out.append(LoadTrace(p, None, {"payload_kg": p, "fitness": 0.0, "reason": f"refused: {e.reason}"}))
                continue
            row, tr = self._score_load(rig, p, channels)
            out.append(LoadTrace(p, tr, row))
        return out
