"""The paper's studies on this project's model, each beside the paper's own figures.

``feedrig reproduce`` (:mod:`feedrig.commands.reproduce`) runs

1. **step** -- Table 3's three gain sets as 0.1 m steps on ``paper-rigid`` and on
   the flexible rig: settling time and overshoot on the encoder and on the
   interferometer, beside Fig. 16;
2. **sine** -- the same gain sets on the 25 Hz, 50 mm sine of Fig. 18: amplitude
   ratio, phase lag, peak tracking error, whether the peak overshoots the
   reference amplitude;
3. **payload** -- 0, 10 and 20 kg with the AGA rigid-flexible gains on the
   flexible rig as 0.1 m steps (Figs. 20/21): does the response get slower and
   the vibration larger with the payload?
4. **optimisers** -- the AGA (both readings of its adaptive rates) against the
   traditional GA, with CMA-ES and differential evolution beside them, over N
   seeds at one evaluation budget on the tuner's :class:`~feedrig.tuning.RigEvaluator`
   (Fig. 15 and the 18.436 vs 16.896 mean best fitness);
5. **current limit** -- a sensitivity check (not a fit): study 1's steps on the
   flexible rig with a few current-command limits, since the paper's rigs
   have none and draw kiloamperes;

and writes ``report.md`` with PNG figures, ``results.json`` and CSV files.
Every verdict ("agrees"/"disagrees" with a claim of the paper) is computed
from the numbers by a stated rule (:data:`CLAIMS`), and where the model
disagrees the report gives the likely reason. No parameter of any rig is
tuned to the paper's figures; they come from the paper's unpublished ADAMS
rigid-flexible model.

docs/reproduction.md describes the studies, the definitions and a real run.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from datetime import datetime
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from feedrig.analysis import step_report
from feedrig.metrics import sine_metrics
from feedrig.optim.space import PAPER_TABLE3, GainSpace, Gains
from feedrig.rig import SineTest, StepTest, Trace, open_rig

__all__ = [
    "ReproduceInterrupted",
    "PAPER",
    "GAIN_SETS",
    "GAIN_LABELS",
    "ALGORITHMS",
    "ReproduceConfig",
    "QUICK",
    "default_out_dir",
    "study_step",
    "study_sine",
    "study_payload",
    "study_optimisers",
    "study_current_limit",
    "reproduce",
    "peak_overshoot",
    "oscillation_pp",
    "vibration_metrics",
    "minimum_current_a",
    "check_optimisers",
    "render_report",
    "stderr_progress",
]

#: the gain sets of Table 3, in the paper's order
GAIN_SETS: tuple[str, ...] = ("non_optimized", "ga_control_model", "aga_rigid_flexible")
GAIN_LABELS: dict[str, str] = {
    "non_optimized": "non-optimised",
    "ga_control_model": "GA, control model",
    "aga_rigid_flexible": "AGA, rigid-flexible",
}
#: the algorithms of study 4; the first (the traditional GA) is the reference of the rank tests
ALGORITHMS: tuple[str, ...] = ("ga", "aga", "aga-prose", "cmaes", "de")
ALG_LABELS: dict[str, str] = {
    "ga": "traditional GA", "aga": "AGA (printed rates)", "aga-prose": "AGA (prose rates)",
    "cmaes": "CMA-ES", "de": "differential evolution",
}

#: What the paper reports (its ADAMS rigid-flexible model; not published).
PAPER: dict[str, Any] = {
    "source": 'Yang et al., "A New Performance Optimization Method for Linear Motor Feeding System", '
              "Actuators 2023, 12(6), 233",
    "model": "ADAMS rigid-flexible co-simulation model (unpublished); figures read from the text",
    "fig16_step": {
        "step_m": 0.1,
        "gain_sets": {
            "non_optimized": {"settling_time_s": 0.035, "overshoot_pct": 27.0},
            "ga_control_model": {"settling_time_s": 0.027, "overshoot_pct": 69.0},
            "aga_rigid_flexible": {"settling_time_s": 0.020, "overshoot_pct": 13.0},
        },
        "note": "the abstract pairs 13 % and 27 % the other way round (non-optimised 13 %, AGA 27 %?)",
    },
    "fig18_sine": {
        "frequency_hz": 25.0, "amplitude_m": 0.05,
        "statements": [
            "the non-optimised system has a large following error and peak overshoot",
            "the control-model-optimised system responds faster but overshoots the peak",
            "the AGA rigid-flexible-optimised system has no peak overshoot and is faster",
        ],
    },
    "fig20_payload": {
        "payloads_kg": [0.0, 10.0, 20.0], "step_m": 0.1, "gain_set": "aga_rigid_flexible",
        "statement": "the displacement response becomes slower and the vibration increases as the load increases",
    },
    "aga_vs_ga": {
        "runs": 100, "mean_best_fitness": {"aga": 18.436, "ga": 16.896},
        "population": None, "generations": None, "gene_ranges": None,
        "note": "population, generation count and gene ranges are not given",
    },
}

#: a peak above the reference amplitude by more than this fraction counts as an overshoot
PEAK_TOL = 1e-3
#: the step study's peak "overshoots" when above this [%] (numerical floor, not a claim)
OVERSHOOT_FLOOR_PCT = 1.0


@dataclass(frozen=True)
class ReproduceConfig:
    """The sizes and settings of a reproduction run."""

    rig: str = "paper-flexible"  # the flexible rig of studies 1-5 (a name or a rig file)
    rigid_rig: str = "paper-rigid"
    link: str = "linked"
    seed: int = 0  # rig noise seed; the optimiser seeds are seed, seed + 1, ...
    step_amplitude_m: float = 0.1
    step_duration_s: float = 0.1
    sine_frequency_hz: float = 25.0
    sine_amplitude_m: float = 0.05
    sine_duration_s: float = 0.2
    payloads_kg: tuple[float, ...] = (0.0, 10.0, 20.0)
    payload_gain_set: str = "aga_rigid_flexible"
    seeds: int = 30
    population: int = 20
    generations: int = 99
    algorithms: tuple[str, ...] = ALGORITHMS
    cmaes_population: int | None = None  # None: cma's default 4 + floor(3 ln 5) = 8
    reach: float | None = None  # None: the pooled median of all runs' best fitness
    workers: int = 1
    current_limits_a: tuple[float, ...] = (math.inf, 1000.0, 300.0, 100.0)
    payload_limit_a: float | None = 300.0  # study 3's sensitivity repeat; None: none
    quick: bool = False

    @property
    def budget(self) -> int:
        """Evaluations per optimiser run: population x (generations + 1) (:func:`feedrig.tuning.default_budget`)."""
        from feedrig.tuning import default_budget

        return default_budget(self.population, self.generations)


#: the --quick sizes (the tests): every study, tiny optimiser budget
QUICK: dict[str, Any] = {"seeds": 3, "population": 8, "generations": 3, "current_limits_a": (math.inf, 300.0)}


def default_out_dir(root: str | os.PathLike[str] = "runs") -> Path:
    """``runs/reproduce-<YYYYmmdd-HHMMSS>`` (``-2``, ``-3``... if taken)."""
    from feedrig.tuning_outputs import unused_path

    return unused_path(Path(root) / f"reproduce-{datetime.now().strftime('%Y%m%d-%H%M%S')}")


# ---- metrics beyond analysis.py ----------------------------------------------------------------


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


def vibration_metrics(tr: Trace, amplitude_m: float, encoder_settling_s: float | None) -> dict[str, Any]:
    """The vibration measures of study 3.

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


def _monotone_up(vals: Sequence[float | None]) -> bool:
    v = [x for x in vals]
    if any(x is None or not math.isfinite(float(x)) for x in v):
        return False
    return all(float(b) > float(a) for a, b in zip(v, v[1:]))


# ---- study 1: steps -----------------------------------------------------------------------------


def _step_row(rig_name: str, name: str, tr: Trace, amplitude_m: float, paper: Mapping[str, Any] | None) -> dict[str, Any]:
    rep = step_report(tr, amplitude_m=amplitude_m)
    ifm = rep.get("interferometer", {})
    row = {
        "rig": rig_name, "gain_set": name, "gains": rep["gains"], "payload_kg": rep["payload_kg"],
        "encoder": {k: rep[k] for k in ("settling_time_s", "settled", "overshoot_pct", "rise_time_s", "iae",
                                         "iso", "fitness", "steady_state_error_m")},
        "interferometer": {k: ifm.get(k) for k in ("settling_time_s", "overshoot_pct", "rise_time_s", "iae",
                                                    "fitness")},
        "peak_current_a": rep["peak_current_a"], "faults": rep["faults"], "limit_events": rep["limit_events"],
    }
    row["interferometer"]["settled"] = bool(ifm.get("settling_time_s", math.inf) < float(tr.t_s[-1]))
    row["paper"] = dict(paper) if paper is not None else None
    return row


def study_step(cfg: ReproduceConfig) -> tuple[dict[str, Any], dict[str, dict[str, Trace]]]:
    """Study 1: Table 3 on the rigid and the flexible rig (Fig. 16)."""
    test = StepTest(cfg.step_amplitude_m, cfg.step_duration_s)
    rows: list[dict[str, Any]] = []
    traces: dict[str, dict[str, Trace]] = {}
    facts: dict[str, dict[str, Any]] = {}
    paper = PAPER["fig16_step"]["gain_sets"]
    for rig in _unique([cfg.rigid_rig, cfg.rig]):
        with open_rig(rig, link=cfg.link, seed=cfg.seed) as r:
            name = str(r.info["name"])
            facts[name] = rig_facts(rig)
            traces[name] = {}
            for gs in GAIN_SETS:
                r.set_gains(PAPER_TABLE3[gs])
                tr = r.run(test)
                traces[name][gs] = tr
                rows.append(_step_row(name, gs, tr, cfg.step_amplitude_m, paper[gs]))
    return {"test": {"kind": "step", "amplitude_m": cfg.step_amplitude_m, "duration_s": cfg.step_duration_s},
            "rows": rows, "claims": step_claims(rows), "rigs": facts}, traces


def _unique(xs: Iterable[str]) -> list[str]:
    out: list[str] = []
    for x in xs:
        if x not in out:
            out.append(x)
    return out


def _by(rows: Sequence[Mapping[str, Any]], rig: str) -> dict[str, Mapping[str, Any]]:
    return {r["gain_set"]: r for r in rows if r["rig"] == rig}


def step_claims(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The paper's Fig. 16 statements checked on each rig and sensor."""
    out: list[dict[str, Any]] = []
    for rig in _unique(r["rig"] for r in rows):
        b = _by(rows, rig)
        for sensor in ("encoder", "interferometer"):
            ts = {g: float(b[g][sensor]["settling_time_s"]) for g in GAIN_SETS}
            os_ = {g: float(b[g][sensor]["overshoot_pct"]) for g in GAIN_SETS}
            base = {"study": "step", "rig": rig, "sensor": sensor}
            out += [
                dict(base, claim="the AGA rigid-flexible set settles fastest (0.020 s vs 0.027 and 0.035 s)",
                     holds=ts["aga_rigid_flexible"] < min(ts["non_optimized"], ts["ga_control_model"]),
                     model=f"settling {_ms(ts['non_optimized'])} / {_ms(ts['ga_control_model'])} / "
                           f"{_ms(ts['aga_rigid_flexible'])} ms"),
                dict(base, claim="the GA control-model set settles faster than the non-optimised set "
                                 "(0.027 s vs 0.035 s)",
                     holds=ts["ga_control_model"] < ts["non_optimized"],
                     model=f"{_ms(ts['ga_control_model'])} vs {_ms(ts['non_optimized'])} ms"),
                dict(base, claim=f"every set overshoots visibly (13-69 %; here: > {OVERSHOOT_FLOOR_PCT:g} %)",
                     holds=all(v > OVERSHOOT_FLOOR_PCT for v in os_.values()),
                     model="overshoot " + " / ".join(f"{os_[g]:.2f}" for g in GAIN_SETS) + " %"),
                dict(base, claim="the GA control-model set overshoots most (69 %)",
                     holds=os_["ga_control_model"] > max(os_["non_optimized"], os_["aga_rigid_flexible"]),
                     model="overshoot " + " / ".join(f"{os_[g]:.2f}" for g in GAIN_SETS) + " %"),
                dict(base, claim="the AGA set overshoots less than the non-optimised set (13 % vs 27 %)",
                     holds=os_["aga_rigid_flexible"] < os_["non_optimized"],
                     model=f"{os_['aga_rigid_flexible']:.2f} % vs {os_['non_optimized']:.2f} %"),
            ]
    return out


def _ms(s: float) -> str:
    return f"{1e3 * s:.1f}"


# ---- study 2: sine ------------------------------------------------------------------------------


def _sine_row(rig_name: str, name: str, tr: Trace, cfg: ReproduceConfig) -> dict[str, Any]:
    t = tr.t_s
    row: dict[str, Any] = {"rig": rig_name, "gain_set": name, "gains": tr.metadata.get("gains"),
                           "faults": list(tr.faults)}
    cur = tr.channels.get("i_meas_a")
    row["peak_current_a"] = float(np.max(np.abs(cur))) if cur is not None else None
    for sensor, ch in (("encoder", "encoder_m"), ("interferometer", "interferometer_m")):
        m = sine_metrics(t, tr["ref_m"], tr[ch], cfg.sine_frequency_hz)
        whole = peak_overshoot(t, tr[ch], cfg.sine_amplitude_m)
        steady = peak_overshoot(t, tr[ch], cfg.sine_amplitude_m, m["window_start_s"])
        row[sensor] = {
            "amplitude_ratio": m["amplitude_ratio"], "phase_lag_deg": m["phase_lag_deg"],
            "delay_s": m["phase_lag_deg"] / 360.0 / cfg.sine_frequency_hz,
            "peak_tracking_error_m": m["peak_tracking_error_m"], "rms_tracking_error_m": m["rms_tracking_error_m"],
            "peak_m": whole["peak_m"], "peak_overshoot_pct": whole["peak_overshoot_pct"],
            "peak_overshoots": whole["overshoots"],
            "steady_peak_m": steady["peak_m"], "steady_peak_overshoot_pct": steady["peak_overshoot_pct"],
            "steady_peak_overshoots": steady["overshoots"],
            "window_start_s": m["window_start_s"], "window_periods": m["window_periods"],
        }
    return row


def study_sine(cfg: ReproduceConfig) -> tuple[dict[str, Any], dict[str, dict[str, Trace]]]:
    """Study 2: the three gain sets on the 25 Hz, 50 mm sine (Fig. 18)."""
    test = SineTest(cfg.sine_frequency_hz, cfg.sine_amplitude_m, cfg.sine_duration_s)
    rows: list[dict[str, Any]] = []
    traces: dict[str, dict[str, Trace]] = {}
    for rig in _unique([cfg.rigid_rig, cfg.rig]):
        with open_rig(rig, link=cfg.link, seed=cfg.seed) as r:
            name = str(r.info["name"])
            traces[name] = {}
            for gs in GAIN_SETS:
                r.set_gains(PAPER_TABLE3[gs])
                tr = r.run(test)
                traces[name][gs] = tr
                rows.append(_sine_row(name, gs, tr, cfg))
    return {"test": {"kind": "sine", "frequency_hz": cfg.sine_frequency_hz, "amplitude_m": cfg.sine_amplitude_m,
                     "duration_s": cfg.sine_duration_s}, "rows": rows, "claims": sine_claims(rows)}, traces


def sine_claims(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for rig in _unique(r["rig"] for r in rows):
        b = _by(rows, rig)
        for sensor in ("encoder", "interferometer"):
            err = {g: float(b[g][sensor]["peak_tracking_error_m"]) for g in GAIN_SETS}
            lag = {g: float(b[g][sensor]["phase_lag_deg"]) for g in GAIN_SETS}
            ovs = {g: bool(b[g][sensor]["peak_overshoots"]) for g in GAIN_SETS}
            pk = {g: float(b[g][sensor]["peak_overshoot_pct"]) for g in GAIN_SETS}
            base = {"study": "sine", "rig": rig, "sensor": sensor}
            out += [
                dict(base, claim="the non-optimised set has the largest following error",
                     holds=err["non_optimized"] > max(err["ga_control_model"], err["aga_rigid_flexible"]),
                     model="peak tracking error " + " / ".join(f"{1e3 * err[g]:.2f}" for g in GAIN_SETS) + " mm"),
                dict(base, claim="the non-optimised set overshoots the peak",
                     holds=ovs["non_optimized"], model=f"peak {pk['non_optimized']:+.2f} % of the amplitude"),
                dict(base, claim="the control-model set responds faster than the non-optimised set (smaller phase lag)",
                     holds=lag["ga_control_model"] < lag["non_optimized"],
                     model=f"phase lag {lag['ga_control_model']:.1f} vs {lag['non_optimized']:.1f} deg"),
                dict(base, claim="the control-model set overshoots the peak",
                     holds=ovs["ga_control_model"], model=f"peak {pk['ga_control_model']:+.2f} % of the amplitude"),
                dict(base, claim="the AGA set does not overshoot the peak",
                     holds=not ovs["aga_rigid_flexible"], model=f"peak {pk['aga_rigid_flexible']:+.2f} % of the amplitude"),
                dict(base, claim="the AGA set is the fastest (smallest phase lag of the three)",
                     holds=lag["aga_rigid_flexible"] < min(lag["non_optimized"], lag["ga_control_model"]),
                     model="phase lag " + " / ".join(f"{lag[g]:.1f}" for g in GAIN_SETS) + " deg"),
            ]
    return out


# ---- study 3: payloads ---------------------------------------------------------------------------


def _payload_rows(cfg: ReproduceConfig, i_limit_a: float | None) -> tuple[list[dict[str, Any]], dict[str, Trace]]:
    test = StepTest(cfg.step_amplitude_m, cfg.step_duration_s)
    rows: list[dict[str, Any]] = []
    traces: dict[str, Trace] = {}
    for p in cfg.payloads_kg:
        with open_rig(cfg.rig, link=cfg.link, seed=cfg.seed, payload_kg=p) as r:
            if i_limit_a is not None:
                r.set_params({"i_limit_a": i_limit_a})
            r.set_gains(PAPER_TABLE3[cfg.payload_gain_set])
            tr = r.run(test)
            rig_name = str(r.info["name"])
        row = _step_row(rig_name, cfg.payload_gain_set, tr, cfg.step_amplitude_m, None)
        row.pop("paper")
        row["payload_kg"] = float(p)
        row["i_limit_a"] = i_limit_a
        enc_ts = row["encoder"]["settling_time_s"] if row["encoder"]["settled"] else None
        row["vibration"] = vibration_metrics(tr, cfg.step_amplitude_m, enc_ts)
        rows.append(row)
        traces[f"{p:g} kg"] = tr
    return rows, traces


def study_payload(cfg: ReproduceConfig) -> tuple[dict[str, Any], dict[str, Trace]]:
    """Study 3: the AGA gains at 0, 10, 20 kg on the flexible rig (Figs. 20/21);
    with ``cfg.payload_limit_a`` the same again with that current-command limit
    (a sensitivity check: its claims are reported, not counted)."""
    rows, traces = _payload_rows(cfg, None)
    res: dict[str, Any] = {
        "rig": rows[0]["rig"], "gain_set": cfg.payload_gain_set, "gains": PAPER_TABLE3[cfg.payload_gain_set].as_dict(),
        "test": {"kind": "step", "amplitude_m": cfg.step_amplitude_m, "duration_s": cfg.step_duration_s},
        "rows": rows, "claims": payload_claims(rows),
        "rig_by_payload": [rig_facts(cfg.rig, p) for p in cfg.payloads_kg]}
    if cfg.payload_limit_a is not None:
        lrows, _ = _payload_rows(cfg, cfg.payload_limit_a)
        res["limited"] = {"i_limit_a": cfg.payload_limit_a, "rows": lrows, "claims": payload_claims(lrows)}
    return res, traces


def payload_claims(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    kg = " / ".join(f"{r['payload_kg']:g}" for r in rows) + " kg"
    for sensor in ("encoder", "interferometer"):
        rise = [float(r[sensor]["rise_time_s"]) for r in rows]
        ts = [float(r[sensor]["settling_time_s"]) for r in rows]
        osc = [float(r["vibration"]["oscillation_pp_m"][sensor]) for r in rows]
        base = {"study": "payload", "rig": rows[0]["rig"] if rows else "", "sensor": sensor}
        out += [
            dict(base, claim="slower with more payload: the 10-90 % rise time grows",
                 holds=_monotone_up(rise), model="rise " + " / ".join(_ms(v) for v in rise) + f" ms at {kg}"),
            dict(base, claim="slower with more payload: the 2 % settling time grows",
                 holds=_monotone_up(ts), model="settling " + " / ".join(_ms(v) for v in ts) + f" ms at {kg}"),
            dict(base, claim="more vibration with more payload: the oscillation about the target from the first overshoot peak grows",
                 holds=_monotone_up(osc), model="oscillation p-p " + " / ".join(f"{1e6 * v:.1f}" for v in osc) + " um"),
        ]
    rel = [float(r["vibration"]["relative_pp_m"]) for r in rows]
    rres = [r["vibration"]["relative_residual_pp_m"] for r in rows]
    rig = rows[0]["rig"] if rows else ""
    out += [{"study": "payload", "rig": rig, "sensor": "interferometer - encoder",
             "claim": "more vibration with more payload: the peak-to-peak of interferometer - encoder grows",
             "holds": _monotone_up(rel), "model": "relative p-p " + " / ".join(f"{1e6 * v:.1f}" for v in rel) + " um"},
            {"study": "payload", "rig": rig, "sensor": "interferometer - encoder",
             "claim": "more vibration with more payload: interferometer - encoder after the encoder settled grows",
             "holds": _monotone_up(rres),
             "model": "residual relative p-p " + " / ".join("-" if v is None else f"{1e6 * v:.2f}" for v in rres)
                      + " um"}]
    return out


# ---- study 4: optimisers ---------------------------------------------------------------------------

_EVAL: Any = None


def _evaluator_kwargs(cfg: ReproduceConfig) -> dict[str, Any]:
    return {"rig": cfg.rig, "link": cfg.link, "amplitude_m": cfg.step_amplitude_m,
            "duration_s": cfg.step_duration_s, "seed": cfg.seed}


def _pool_worker_init(kw: dict[str, Any]) -> None:
    """A pool worker: Ctrl-C (sent to the whole process group) is the calling process's to
    handle (it saves the report so far and ends the pool); then its evaluator."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _worker_init(kw)


def _worker_init(kw: dict[str, Any]) -> None:
    global _EVAL
    from feedrig.tuning import RigEvaluator

    _EVAL = RigEvaluator(kw.pop("rig"), kw.pop("link"), workers=1, **kw)
    _EVAL.start()


def _population(cfg: ReproduceConfig, alg: str) -> int | None:
    return cfg.cmaes_population if alg == "cmaes" else cfg.population


def _one_run(task: tuple[str, int, int | None, int]) -> dict[str, Any]:
    """One tuning run on this process's evaluator: (algorithm, seed, population, budget)."""
    from feedrig.tuning import budget_limits, tune

    alg, seed, pop, budget = task
    assert _EVAL is not None
    t0 = time.perf_counter()
    # the generation limit never binds before the budget does (as feedrig compare and tune)
    res = tune(_EVAL, alg, seed=seed, population=pop, **budget_limits(budget))
    return {"algorithm": alg, "seed": seed, "best_fitness": float(res.best_fitness),
            "evaluations": int(res.evaluations), "generations": len(res.history), "stop_reason": res.stop_reason,
            "infeasible": sum(1 for r in res.records if r.reason),
            "best_gains": res.best_gains.as_dict() if res.best_gains is not None else None,
            "history": [[h.generation, h.evaluations, h.best_fitness, h.mean_fitness] for h in res.history],
            "wall_s": time.perf_counter() - t0}


def check_optimisers(cfg: ReproduceConfig) -> None:
    from feedrig.optim import GainSpace
    from feedrig.tuning import ALGORITHMS as KNOWN, budget_limits, check_link_pairs, make_optimiser

    check_link_pairs(cfg.link, cfg.workers)  # one evaluator per worker process, all open at once
    for a in cfg.algorithms:
        if a not in KNOWN:
            raise ValueError(f"unknown algorithm {a!r} (known: {', '.join(KNOWN)})")
        make_optimiser(a, GainSpace(), np.random.default_rng(0), population=_population(cfg, a),
                       **budget_limits(cfg.budget))


def study_optimisers(cfg: ReproduceConfig, progress: Callable[[int, int, str], None] | None = None,
                     runs: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """Study 4: every algorithm over ``cfg.seeds`` seeds at ``cfg.budget``
    evaluations on the tuner's RigEvaluator (one evaluator per worker
    process; each run is a pure function of its algorithm and seed, so the
    result does not depend on the number of workers)."""
    global _EVAL
    from scipy.stats import mannwhitneyu

    from feedrig.tuning import compare_stats

    check_optimisers(cfg)
    seeds = [cfg.seed + i for i in range(cfg.seeds)]
    tasks = [(a, s, _population(cfg, a), cfg.budget) for a in cfg.algorithms for s in seeds]
    kw = _evaluator_kwargs(cfg)
    runs = [] if runs is None else runs  # the caller's list: it keeps the runs an interrupt cuts short
    t0 = time.perf_counter()
    if cfg.workers <= 1:
        _worker_init(dict(kw))
        try:
            table3 = {g: _EVAL.score(PAPER_TABLE3[g]).fitness for g in GAIN_SETS}
            info = _EVAL.describe()
            for i, tk in enumerate(tasks):
                runs.append(_one_run(tk))
                if progress:
                    progress(i + 1, len(tasks), f"{tk[0]} seed {tk[1]}")
        finally:
            # closed before study 5 opens its rig (over CAN only one pair may be open)
            _EVAL.close()
            _EVAL = None
    else:
        from feedrig.tuning import RigEvaluator

        with RigEvaluator(kw["rig"], kw["link"], workers=1, amplitude_m=kw["amplitude_m"],
                          duration_s=kw["duration_s"], seed=kw["seed"]) as ev:
            table3 = {g: ev.score(PAPER_TABLE3[g]).fitness for g in GAIN_SETS}
            info = ev.describe()
        pool = ProcessPoolExecutor(max_workers=cfg.workers, mp_context=get_context("spawn"),
                                   initializer=_pool_worker_init, initargs=(dict(kw),))
        try:
            futs = [pool.submit(_one_run, tk) for tk in tasks]
            for i, (tk, f) in enumerate(zip(tasks, futs)):
                runs.append(f.result())
                if progress:
                    progress(i + 1, len(tasks), f"{tk[0]} seed {tk[1]}")
        except BaseException:
            # interrupted (or a run failed): the runs in flight are dropped, the workers ended now
            # (shutdown would wait for every task)
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    wall = time.perf_counter() - t0
    info["workers"] = cfg.workers
    best = {a: [r["best_fitness"] for r in runs if r["algorithm"] == a] for a in cfg.algorithms}
    pooled = np.concatenate([np.asarray(v, dtype=np.float64) for v in best.values()])
    reach = float(cfg.reach) if cfg.reach is not None else float(np.median(pooled))
    stats = compare_stats(best, reach)
    for a in cfg.algorithms:
        x = np.asarray(best[a], dtype=np.float64)
        stats[a]["reached_table3_aga"] = int(np.sum(x >= table3["aga_rigid_flexible"]))
        stats[a]["mean_evaluations"] = float(np.mean([r["evaluations"] for r in runs if r["algorithm"] == a]))
        stats[a]["median_run_seed"] = _median_run(runs, a)["seed"]
        gs = [r["best_gains"] for r in runs if r["algorithm"] == a and r["best_gains"]]
        stats[a]["median_best_gains"] = ({k: float(np.median([g[k] for g in gs])) for k in gs[0]} if gs else None)
    tests: dict[str, Any] = {}
    for x_name, y_name in (("aga", "ga"), ("aga-prose", "ga"), ("aga", "aga-prose")):
        if x_name in best and y_name in best:
            tests[f"{x_name} vs {y_name}"] = _rank_test(best[x_name], best[y_name], mannwhitneyu)
    return {
        "evaluator": info, "algorithms": list(cfg.algorithms), "reference": cfg.algorithms[0],
        "seeds": seeds, "budget": cfg.budget, "population": cfg.population,
        "cmaes_population": cfg.cmaes_population if cfg.cmaes_population is not None else 8,
        "de_members": 5 * max(1, int(round(cfg.population / 5))),
        "generations_equivalent": cfg.generations,
        "reach_fitness": reach, "reach_rule": "given with --reach" if cfg.reach is not None else
        "the median of the best fitness of all runs of all algorithms",
        "table3_fitness": table3, "stats": stats, "rank_tests": tests, "runs": runs, "wall_s": wall,
        "claims": optimiser_claims(best, tests), "rig_facts": rig_facts(cfg.rig),
        "kp_range": [GainSpace().kp.low, GainSpace().kp.high],
    }


def _rank_test(x: Sequence[float], y: Sequence[float], mwu: Any) -> dict[str, Any]:
    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if np.ptp(np.concatenate([a, b])) == 0.0:
        return {"p_two_sided": 1.0, "p_greater": 1.0, "u_statistic": float(a.size * b.size) / 2.0}
    two = mwu(a, b, alternative="two-sided")
    gt = mwu(a, b, alternative="greater")
    return {"p_two_sided": float(two.pvalue), "p_greater": float(gt.pvalue), "u_statistic": float(two.statistic)}


def _median_run(runs: Sequence[Mapping[str, Any]], alg: str) -> Mapping[str, Any]:
    """The run whose best fitness is the median (the lower middle one for an even count)."""
    mine = sorted((r for r in runs if r["algorithm"] == alg), key=lambda r: (r["best_fitness"], r["seed"]))
    return mine[(len(mine) - 1) // 2]


def optimiser_claims(best: Mapping[str, Sequence[float]], tests: Mapping[str, Any]) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    if "ga" not in best:
        return out
    ga = float(np.mean(best["ga"]))
    for a in ("aga", "aga-prose"):
        if a not in best:
            continue
        m = float(np.mean(best[a]))
        t = tests[f"{a} vs ga"]
        out.append({"study": "optimisers", "rig": "", "sensor": "encoder (fitness)",
                    "claim": f"{ALG_LABELS[a]} reaches a higher mean best fitness than the traditional GA "
                             "(18.436 vs 16.896, +9.1 %)",
                    "holds": m > ga, "significant": t["p_two_sided"] < 0.05,
                    "model": f"{m:.4g} vs {ga:.4g} ({100 * (m / ga - 1):+.1f} %), Mann-Whitney U "
                             f"p = {t['p_two_sided']:.3g} (two-sided)"})
    return out


# ---- study 5: current limit (sensitivity) ------------------------------------------------------------


def study_current_limit(cfg: ReproduceConfig) -> dict[str, Any]:
    """Study 5 (a sensitivity check, not a fit): study 1's steps on the flexible
    rig with a current-command limit pushed as the firmware's ``i_limit_a``."""
    test = StepTest(cfg.step_amplitude_m, cfg.step_duration_s)
    rows: list[dict[str, Any]] = []
    for lim in cfg.current_limits_a:
        with open_rig(cfg.rig, link=cfg.link, seed=cfg.seed) as r:
            r.set_params({"i_limit_a": lim})
            name = str(r.info["name"])
            for gs in GAIN_SETS:
                r.set_gains(PAPER_TABLE3[gs])
                row = _step_row(name, gs, r.run(test), cfg.step_amplitude_m, None)
                row.pop("paper")
                row["i_limit_a"] = lim
                rows.append(row)
    return {"rig": rows[0]["rig"] if rows else cfg.rig, "limits_a": list(cfg.current_limits_a), "rows": rows,
            "rig_facts": rig_facts(cfg.rig)}


def minimum_current_a(distance_m: float, time_s: float, mass_kg: float, kf_n_a: float) -> float:
    """The smallest peak current that moves ``mass_kg`` by ``distance_m`` from
    rest to rest in ``time_s`` (bang-bang: a = 4 d / t^2)."""
    return 4.0 * distance_m / time_s ** 2 * mass_kg / kf_n_a


# ---- what the report may say about a rig ----------------------------------------------------------------

#: a mode "moves the table along X" when its encoder participation is at least this
X_PARTICIPATION = 0.01


def _mode(m: Mapping[str, Any]) -> dict[str, float]:
    return {k: float(m[k]) for k in ("frequency_hz", "damping_ratio", "modal_mass_kg", "participation_encoder",
                                     "participation_mirror")}


def _ringing_score(m: Mapping[str, float]) -> float:
    """How much a mode shows in interferometer - encoder under the motor
    force (applied at the read head's X): |phi_enc (phi_mir - phi_enc)| / (m w^2)."""
    w = 2.0 * math.pi * m["frequency_hz"]
    return abs(m["participation_encoder"] * (m["participation_mirror"] - m["participation_encoder"])) / (
        m["modal_mass_kg"] * w * w)


def rig_facts(rig: str | os.PathLike[str], payload_kg: float | None = None) -> dict[str, Any]:
    """What the report's reasons say about a rig, taken from the rig itself
    (never from the shipped paper rigs): its description, mechanics and drive
    limits (``_native.rig_info``), its moving mass and modes at the payload
    (``_native.rig_modes``), the thrust constant and, where the rig file sets
    them, the guide damping C_x and the mirror and encoder heights (the rig
    file; absent keys take the simulator's defaults, given as None here).

    ``overdamped_x_modes``: the flexible modes with a damping ratio above 1
    that move the table along X (encoder participation >= X_PARTICIPATION);
    ``ringing_mode``: the lightly damped mode (ratio < 1) that shows most in
    interferometer - encoder (:func:`_ringing_score`), None without one;
    ``pitch``: whether it moves mirror and encoder in opposite directions."""
    import tomllib

    from feedrig import _native  # type: ignore[attr-defined]
    from feedrig.rig import resolve_rig

    path = resolve_rig(rig)
    info = _native.rig_info(str(path), payload_kg)
    drive = {str(k): float(v) for k, v in info["drive"]}
    modes = [_mode(m) for m in _native.rig_modes(str(path), payload_kg)]
    with open(path, "rb") as f:
        doc = tomllib.load(f)
    mech = doc.get("mechanics", {})
    rigid = [m for m in modes if m["frequency_hz"] == 0.0]
    flex = [m for m in modes if m["frequency_hz"] > 0.0]
    over = [m for m in flex if m["damping_ratio"] > 1.0 and abs(m["participation_encoder"]) >= X_PARTICIPATION]
    light = [m for m in flex if m["damping_ratio"] < 1.0]
    ring = max(light, key=_ringing_score) if light else None
    i_lim, u_lim = drive.get("i_limit_a", math.inf), drive.get("u_limit_v", math.inf)

    def opt(table: str, key: str) -> float | None:
        v = mech.get(table, {}).get(key)
        return None if v is None else float(v)

    return {
        "name": str(info["name"]), "description": str(info.get("description", "")),
        "mechanics": str(info["mechanics"]), "payload_kg": float(info["payload_kg"]),
        "i_limit_a": i_lim, "u_limit_v": u_lim,
        "current_limited": math.isfinite(i_lim), "voltage_limited": math.isfinite(u_lim),
        "moving_mass_kg": rigid[0]["modal_mass_kg"] if rigid else math.nan,
        "thrust_constant_n_a": float(doc["motor"]["thrust_constant_n_a"]),
        "guide_c_x_n_s_m": opt("guide_joint", "c_x_n_s_m"),
        "mirror_z_m": opt("mirror", "z_m"), "encoder_z_m": opt("encoder", "z_m"),
        "modes": flex, "overdamped_x_modes": over, "ringing_mode": ring,
        "pitch": bool(ring is not None and ring["participation_encoder"] * ring["participation_mirror"] < 0.0),
    }


def _limits_text(f: Mapping[str, Any]) -> str:
    """``no current or voltage limits`` / ``a 20 A current limit and a 280 V voltage limit``."""
    parts = [f"a {f['i_limit_a']:g} A current limit" if f["current_limited"] else "",
             f"a {f['u_limit_v']:g} V voltage limit" if f["voltage_limited"] else ""]
    return " and ".join(p for p in parts if p) or "no current or voltage limits"


def _at_current_limit(row: Mapping[str, Any]) -> bool:
    """The drive reported its current limit during the run (``limit_events``)."""
    return "current" in (row.get("limit_events") or [])


def _current_a(a: float) -> str:
    return f"{a / 1e3:.1f} kA" if a >= 1e3 else f"{a:.0f} A"


def _cx_text(f: Mapping[str, Any]) -> str:
    c = f.get("guide_c_x_n_s_m")
    return "the guide joint's damper C_x" + (f" = {c:g} N s/m" if c is not None else "")


def _range_hz(ms: Sequence[Mapping[str, float]]) -> str:
    lo, hi = min(m["frequency_hz"] for m in ms), max(m["frequency_hz"] for m in ms)
    return f"{lo:.0f} Hz" if round(lo) == round(hi) else f"{lo:.0f}-{hi:.0f} Hz"


# ---- figures -------------------------------------------------------------------------------------------

_COLORS = {"non_optimized": "tab:blue", "ga_control_model": "tab:orange", "aga_rigid_flexible": "tab:green"}
_DPI = 90


def _save(fig: Any, path: Path) -> None:
    """Save a figure as a small PNG: rendered at _DPI, then reduced to a
    256-colour palette (line plots lose nothing visible, the file shrinks 3-4x)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, dpi=_DPI, format="png")
    try:
        from PIL import Image

        buf.seek(0)
        with Image.open(buf) as im:
            im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
    except ImportError:  # pragma: no cover - Pillow comes with matplotlib
        Path(path).write_bytes(buf.getvalue())


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_steps(traces: Mapping[str, Mapping[str, Trace]], path: Path, amplitude_m: float) -> None:
    """Fig. 16: per rig the whole response and a zoom on the 2 % band (encoder solid, interferometer dashed)."""
    plt = _plt()
    rigs = list(traces)
    fig, axes = plt.subplots(len(rigs), 2, figsize=(10, 3.3 * len(rigs)), squeeze=False)
    for i, rig in enumerate(rigs):
        for j in range(2):
            ax = axes[i][j]
            first = next(iter(traces[rig].values()))
            ax.plot(first.t_s * 1e3, first["ref_m"] * 1e3, "k--", lw=0.9, label="reference")
            for gs, tr in traces[rig].items():
                c = _COLORS.get(gs)
                ax.plot(tr.t_s * 1e3, tr["encoder_m"] * 1e3, color=c, lw=1.3, label=f"{GAIN_LABELS[gs]} (encoder)")
                ax.plot(tr.t_s * 1e3, tr["interferometer_m"] * 1e3, color=c, lw=0.9, ls=":",
                        label=f"{GAIN_LABELS[gs]} (interferometer)")
            ax.grid(True, alpha=0.3)
            if j == 1:
                a = amplitude_m * 1e3
                for k in (0.98, 1.02):
                    ax.axhline(a * k, color="grey", lw=0.7)
                ax.set_ylim(a * 0.95, a * 1.03)
                ax.set_title(f"{rig}: zoom on the 2 % band", fontsize=9)
            else:
                ax.set_title(f"{rig}: {amplitude_m * 1e3:g} mm step (as Fig. 16)", fontsize=9)
                ax.set_ylabel("position [mm]")
            if i == len(rigs) - 1:
                ax.set_xlabel("time [ms]")
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_sines(traces: Mapping[str, Mapping[str, Trace]], path: Path, amplitude_m: float) -> None:
    """Fig. 18: per rig the tracking (encoder) and the tracking error."""
    plt = _plt()
    rigs = list(traces)
    fig, axes = plt.subplots(len(rigs), 2, figsize=(10, 3.3 * len(rigs)), squeeze=False)
    for i, rig in enumerate(rigs):
        first = next(iter(traces[rig].values()))
        ax, ae = axes[i]
        ax.plot(first.t_s * 1e3, first["ref_m"] * 1e3, "k--", lw=0.9, label="reference")
        for gs, tr in traces[rig].items():
            c = _COLORS.get(gs)
            ax.plot(tr.t_s * 1e3, tr["encoder_m"] * 1e3, color=c, lw=1.2, label=GAIN_LABELS[gs])
            ae.plot(tr.t_s * 1e3, (tr["ref_m"] - tr["encoder_m"]) * 1e3, color=c, lw=1.1, label=GAIN_LABELS[gs])
        for k in (-1, 1):
            ax.axhline(k * amplitude_m * 1e3, color="grey", lw=0.7)
        ax.set_title(f"{rig}: 25 Hz, {amplitude_m * 1e3:g} mm sine (as Fig. 18), encoder", fontsize=9)
        ax.set_ylabel("position [mm]")
        ae.set_title(f"{rig}: tracking error r - x (encoder)", fontsize=9)
        ae.set_ylabel("error [mm]")
        for a in (ax, ae):
            a.grid(True, alpha=0.3)
            if i == len(rigs) - 1:
                a.set_xlabel("time [ms]")
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_payloads(traces: Mapping[str, Trace], path: Path, amplitude_m: float, rig: str) -> None:
    """Figs. 20/21: the responses at each payload, the zoom, interferometer - encoder."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    first = next(iter(traces.values()))
    a = amplitude_m * 1e3
    for ax in axes[:2]:
        ax.plot(first.t_s * 1e3, first["ref_m"] * 1e3, "k--", lw=0.9, label="reference")
    for (label, tr), c in zip(traces.items(), ("tab:blue", "tab:orange", "tab:red", "tab:purple", "tab:brown")):
        for ax in axes[:2]:
            ax.plot(tr.t_s * 1e3, tr["encoder_m"] * 1e3, color=c, lw=1.3, label=f"{label} (encoder)")
            ax.plot(tr.t_s * 1e3, tr["interferometer_m"] * 1e3, color=c, lw=0.9, ls=":", label=f"{label} (interferometer)")
        axes[2].plot(tr.t_s * 1e3, (tr["interferometer_m"] - tr["encoder_m"]) * 1e6, color=c, lw=1.1, label=label)
    axes[0].set_title(f"{rig}: {a:g} mm step, AGA gains, by payload (as Fig. 20)", fontsize=9)
    axes[0].set_ylabel("position [mm]")
    axes[0].legend(fontsize=7, loc="lower right")
    for k in (0.98, 1.02):
        axes[1].axhline(a * k, color="grey", lw=0.7)
    axes[1].set_ylim(a * 0.95, a * 1.03)
    axes[1].set_title("zoom on the 2 % band", fontsize=9)
    axes[2].set_title("vibration: interferometer - encoder", fontsize=9)
    axes[2].set_ylabel("[um]")
    axes[2].legend(fontsize=7)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("time [ms]")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_convergence(opt: Mapping[str, Any], path: Path) -> None:
    """Fig. 15: the median run of each algorithm (best so far solid, population
    mean dotted) against the evaluations; right, every run's best fitness."""
    plt = _plt()
    runs = opt["runs"]
    algs = list(opt["algorithms"])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5.0), gridspec_kw={"width_ratios": [1.6, 1]})
    colors = dict(zip(ALGORITHMS, ("tab:blue", "tab:green", "tab:olive", "tab:purple", "tab:red")))
    for a in algs:
        r = _median_run(runs, a)
        h = np.asarray(r["history"], dtype=np.float64)
        c = colors.get(a)
        a1.plot(h[:, 1], h[:, 2], color=c, lw=1.6, label=f"{ALG_LABELS[a]} (seed {r['seed']}): best")
        if a in ("ga", "aga", "aga-prose"):
            a1.plot(h[:, 1], h[:, 3], color=c, lw=0.9, ls=":", label=f"{ALG_LABELS[a]}: population mean")
    a1.axhline(opt["table3_fitness"]["aga_rigid_flexible"], color="k", ls="--", lw=0.8,
               label="Table 3 AGA gains on this rig")
    a1.set_xlabel("evaluations")
    a1.set_ylabel("fitness F (Eq. 5)")
    a1.set_title(f"median run of {len(opt['seeds'])} per algorithm, {opt['budget']} evaluations (as Fig. 15)",
                 fontsize=9)
    a1.grid(True, alpha=0.3)
    a1.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, frameon=False)
    data = [[r["best_fitness"] for r in runs if r["algorithm"] == a] for a in algs]
    a2.boxplot(data, tick_labels=algs)
    for i, d in enumerate(data):
        a2.plot(np.full(len(d), i + 1.0), d, "k.", alpha=0.4, ms=3)
    a2.axhline(opt["reach_fitness"], color="r", ls="--", lw=0.8, label=f"reach F = {opt['reach_fitness']:.4g}")
    a2.set_ylabel("best fitness of a run")
    a2.grid(True, alpha=0.3)
    a2.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_current_limit(cl: Mapping[str, Any], path: Path) -> None:
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
    lims = list(cl["limits_a"])
    xs = np.arange(len(lims))
    for gs in GAIN_SETS:
        rows = [r for r in cl["rows"] if r["gain_set"] == gs]
        a1.plot(xs, [1e3 * r["encoder"]["settling_time_s"] for r in rows], "o-", color=_COLORS[gs], label=GAIN_LABELS[gs])
        a2.plot(xs, [r["encoder"]["overshoot_pct"] for r in rows], "o-", color=_COLORS[gs], label=GAIN_LABELS[gs])
        ps = PAPER["fig16_step"]["gain_sets"][gs]
        a1.axhline(1e3 * ps["settling_time_s"], color=_COLORS[gs], ls=":", lw=0.9)
    labels = ["none" if not math.isfinite(v) else f"{v:g}" for v in lims]
    for a in (a1, a2):
        a.set_xticks(xs, labels)
        a.set_xlabel("current-command limit i_limit_a [A]")
        a.grid(True, alpha=0.3)
    a1.set_ylabel("settling time, encoder [ms]\n(dotted: the paper's Fig. 16)")
    a2.set_ylabel("overshoot, encoder [%]")
    a1.legend(fontsize=7)
    fig.suptitle(f"{cl['rig']}: sensitivity to a current limit (not a fit)", fontsize=9)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


# ---- files ---------------------------------------------------------------------------------------------


def _finite(o: Any) -> Any:
    from feedrig.tuning_outputs import finite_json

    return finite_json(o)


def _write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(_finite(obj), indent=2, default=str) + "\n")


def _csv(path: Path, cols: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(cols), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else ("" if v is None else v)) for k, v in r.items()})


def _flat_step(r: Mapping[str, Any]) -> dict[str, Any]:
    d: dict[str, Any] = {"rig": r["rig"], "gain_set": r["gain_set"], "payload_kg": r.get("payload_kg"),
                         "i_limit_a": r.get("i_limit_a"), "peak_current_a": r["peak_current_a"],
                         "faults": ";".join(r["faults"])}
    for s in ("encoder", "interferometer"):
        for k, v in r[s].items():
            d[f"{s}_{k}"] = v
    if r.get("paper"):
        d["paper_settling_time_s"] = r["paper"]["settling_time_s"]
        d["paper_overshoot_pct"] = r["paper"]["overshoot_pct"]
    if "vibration" in r:
        v = r["vibration"]
        d["relative_pp_m"] = v["relative_pp_m"]
        d["relative_residual_pp_m"] = v["relative_residual_pp_m"]
        for s in ("encoder", "interferometer"):
            d[f"{s}_oscillation_pp_m"] = v["oscillation_pp_m"][s]
    return d


def _write_csvs(out: Path, res: Mapping[str, Any]) -> list[str]:
    files: list[str] = []
    st = res["studies"]

    def put(name: str, rows: list[dict[str, Any]]) -> None:
        if rows:
            cols: list[str] = []
            for r in rows:
                for k in r:
                    if k not in cols:
                        cols.append(k)
            _csv(out / name, cols, rows)
            files.append(name)

    if "step" in st:
        put("step.csv", [_flat_step(r) for r in st["step"]["rows"]])
    if "sine" in st:
        rows = []
        for r in st["sine"]["rows"]:
            d: dict[str, Any] = {"rig": r["rig"], "gain_set": r["gain_set"], "peak_current_a": r["peak_current_a"]}
            for s in ("encoder", "interferometer"):
                for k, v in r[s].items():
                    d[f"{s}_{k}"] = v
            rows.append(d)
        put("sine.csv", rows)
    if "payload" in st:
        put("payload.csv", [_flat_step(r) for r in st["payload"]["rows"]])
    if "current_limit" in st:
        put("current_limit.csv", [_flat_step(r) for r in st["current_limit"]["rows"]])
    if "optimisers" in st:
        o = st["optimisers"]
        put("optimiser_runs.csv", [{k: v for k, v in r.items() if k not in ("history", "best_gains")}
                                   | (r["best_gains"] or {}) for r in o["runs"]])
        put("optimiser_stats.csv", [{"algorithm": a, **o["stats"][a]} for a in o["algorithms"]])
        conv = []
        for a in o["algorithms"]:
            r = _median_run(o["runs"], a)
            for g, e, b, m in r["history"]:
                conv.append({"algorithm": a, "seed": r["seed"], "generation": g, "evaluations": e,
                             "best_fitness": b, "mean_fitness": m})
        put("convergence_median_run.csv", conv)
    claims = [c for c in res["claims"]]
    put("claims.csv", [{k: c.get(k) for k in ("study", "rig", "sensor", "claim", "holds", "model")} for c in claims])
    return files


# ---- the whole run ---------------------------------------------------------------------------------------


def reproduce(cfg: ReproduceConfig, out: Path, *, record: Mapping[str, Any] | None = None,
              progress: Callable[[int, int, str], None] | None = None,
              log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the studies, write the report folder ``out``, return the results."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "traces").mkdir(exist_ok=True)
    studies: dict[str, Any] = {}
    opt_runs: list[dict[str, Any]] = []
    cfg_d = asdict(cfg)
    cfg_d["budget"] = cfg.budget
    _write_json(out / "run.json", dict(record or {}) | {"config": cfg_d, "state": "running"})
    try:
        return _reproduce(cfg, out, studies, opt_runs, record=record, progress=progress, log=log)
    except KeyboardInterrupt as e:
        import signal

        old = {sg: signal.signal(sg, signal.SIG_IGN) for sg in (signal.SIGINT, signal.SIGTERM)}
        try:
            payload = _save_interrupted(out, cfg_d, record, studies, opt_runs, e)
        finally:
            for sg, h in old.items():
                signal.signal(sg, h)
        raise ReproduceInterrupted(int(getattr(e, "signum", signal.SIGINT)), payload) from None


class ReproduceInterrupted(KeyboardInterrupt):
    """``reproduce`` stopped by SIGINT/SIGTERM after saving the report folder so far:
    ``payload`` (what the folder holds), ``signum``."""

    def __init__(self, signum: int, payload: dict[str, Any]) -> None:
        super().__init__("interrupted")
        self.signum = signum
        self.payload = payload


def _save_interrupted(out: Path, cfg_d: dict[str, Any], record: Mapping[str, Any] | None, studies: dict[str, Any],
                      opt_runs: list[dict[str, Any]], e: BaseException) -> dict[str, Any]:
    """An interrupted reproduce: run.json (state interrupted, signal, reason, the studies
    finished), results.json with the finished studies, optimiser_runs.json with every optimiser
    run that finished (study 4 interrupted or not)."""
    import signal
    from datetime import timezone

    signum = int(getattr(e, "signum", signal.SIGINT))
    name = signal.Signals(signum).name
    done = [k for k in ("step", "sine", "payload", "optimisers", "current_limit") if k in studies]
    intr = {"signal": name, "exit_status": 128 + signum, "reason": f"interrupted by {name}",
            "at_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"), "studies_finished": done,
            "optimiser_runs_finished": len(opt_runs), "run_dir": str(out)}
    _write_json(out / "run.json", dict(record or {}) | {"config": cfg_d, "state": "interrupted", "interrupted": intr})
    slim = {k: ({kk: vv for kk, vv in v.items() if kk != "runs"} if k == "optimisers" else v)
            for k, v in studies.items()}
    _write_json(out / "optimiser_runs.json", opt_runs)
    res = {"kind": "reproduce", "state": "interrupted", "interrupted": intr, "config": cfg_d, "studies": slim,
           "out": str(out), "run_dir": str(out), "files": ["run.json", "results.json", "optimiser_runs.json"]}
    _write_json(out / "results.json", res)
    return res


def _reproduce(cfg: ReproduceConfig, out: Path, studies: dict[str, Any], opt_runs: list[dict[str, Any]], *,
               record: Mapping[str, Any] | None, progress: Callable[[int, int, str], None] | None,
               log: Callable[[str], None] | None) -> dict[str, Any]:
    def say(msg: str) -> None:
        if log:
            log(msg)

    t_all = time.perf_counter()
    timing: dict[str, float] = {}
    figures: dict[str, str] = {}

    t0 = time.perf_counter()
    say("study 1: Table 3 steps")
    studies["step"], step_tr = study_step(cfg)
    plot_steps(step_tr, out / "fig16_step.png", cfg.step_amplitude_m)
    figures["step"] = "fig16_step.png"
    for rig, d in step_tr.items():
        for gs, tr in d.items():
            tr.to_csv(out / "traces" / f"step-{rig}-{gs}.csv")
    timing["step"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    say("study 2: 25 Hz sine")
    studies["sine"], sine_tr = study_sine(cfg)
    plot_sines(sine_tr, out / "fig18_sine.png", cfg.sine_amplitude_m)
    figures["sine"] = "fig18_sine.png"
    for rig, d in sine_tr.items():
        for gs, tr in d.items():
            tr.to_csv(out / "traces" / f"sine-{rig}-{gs}.csv")
    timing["sine"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    say("study 3: payloads")
    studies["payload"], pay_tr = study_payload(cfg)
    plot_payloads(pay_tr, out / "fig20_payload.png", cfg.step_amplitude_m, studies["payload"]["rig"])
    figures["payload"] = "fig20_payload.png"
    for label, tr in pay_tr.items():
        tr.to_csv(out / "traces" / f"payload-{label.replace(' ', '')}.csv")
    timing["payload"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    say(f"study 4: {len(cfg.algorithms)} optimisers x {cfg.seeds} seeds x {cfg.budget} evaluations, "
        f"{cfg.workers} worker(s)")
    studies["optimisers"] = study_optimisers(cfg, progress, opt_runs)
    plot_convergence(studies["optimisers"], out / "fig15_convergence.png")
    figures["optimisers"] = "fig15_convergence.png"
    timing["optimisers"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    say("study 5: current-limit sensitivity")
    studies["current_limit"] = study_current_limit(cfg)
    plot_current_limit(studies["current_limit"], out / "current_limit.png")
    figures["current_limit"] = "current_limit.png"
    timing["current_limit"] = time.perf_counter() - t0

    claims = [c for k in ("step", "sine", "payload", "optimisers") for c in studies[k]["claims"]]
    timing["total"] = time.perf_counter() - t_all
    cfg_d = asdict(cfg)
    cfg_d["budget"] = cfg.budget
    res: dict[str, Any] = {
        "kind": "reproduce", "paper": PAPER, "config": cfg_d, "run": dict(record or {}),
        "studies": studies, "claims": claims,
        "summary": {"claims": len(claims), "hold": sum(1 for c in claims if c["holds"]),
                    "disagree": sum(1 for c in claims if not c["holds"]),
                    "by_study": {k: {"claims": sum(1 for c in claims if c["study"] == k),
                                     "hold": sum(1 for c in claims if c["study"] == k and c["holds"])}
                                 for k in ("step", "sine", "payload", "optimisers")}},
        "no_parameter_tuned_to_the_paper": True,
        "figures": figures, "timing_s": timing, "out": str(out),
    }
    files = ["report.md", "results.json", "run.json", "optimiser_runs.json"] + list(figures.values())
    files += _write_csvs(out, res)
    res["files"] = files
    # the per-run histories go to their own file; results.json keeps the rest
    opt_runs = studies["optimisers"]["runs"]
    _write_json(out / "optimiser_runs.json", opt_runs)
    slim = dict(res)
    slim["studies"] = dict(studies)
    slim["studies"]["optimisers"] = {k: v for k, v in studies["optimisers"].items() if k != "runs"}
    slim["studies"]["optimisers"]["runs_file"] = "optimiser_runs.json"
    _write_json(out / "run.json", dict(record or {}) | {"config": cfg_d, "state": "complete"})
    (out / "report.md").write_text(render_report(res))
    _write_json(out / "results.json", slim)
    return slim


def config_with(cfg: ReproduceConfig, **kw: Any) -> ReproduceConfig:
    return replace(cfg, **{k: v for k, v in kw.items() if v is not None})


def stderr_progress() -> Callable[[int, int, str], None] | None:
    if not sys.stderr.isatty():
        return None

    def p(i: int, n: int, what: str) -> None:
        sys.stderr.write(f"\r  optimiser runs {i}/{n} ({what})   ")
        if i == n:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return p



# ---- the report ------------------------------------------------------------------------------------------


def _f(v: Any, fmt: str = ".3g", scale: float = 1.0, none: str = "-") -> str:
    if v is None:
        return none
    try:
        x = float(v) * scale
    except (TypeError, ValueError):
        return str(v)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "none" if x > 0 else "-inf"
    return format(x, fmt)


def _yes(b: Any) -> str:
    return "agrees" if b else "**disagrees**"


def _table(head: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(str(x) for x in r) + " |")
    return "\n".join(lines) + "\n"


def _claims_table(claims: Sequence[Mapping[str, Any]]) -> str:
    """One row per (rig, statement); the encoder and interferometer side by side."""
    groups: dict[tuple[str, str], dict[str, Mapping[str, Any]]] = {}
    for c in claims:
        groups.setdefault((c["rig"], c["claim"]), {})[c["sensor"]] = c
    if all(set(g) <= {"encoder", "interferometer"} for g in groups.values()):
        rows = []
        for (rig, claim), g in groups.items():
            cells = [rig or "-", claim]
            for s in ("encoder", "interferometer"):
                c = g.get(s)
                cells.append("-" if c is None else f"{_yes(c['holds'])}: {c['model']}")
            rows.append(cells)
        return _table(["rig", "the paper says", "encoder", "interferometer"], rows)
    return _table(["rig", "the paper says", "measured on", "this model", "verdict"],
                  ([c["rig"] or "-", c["claim"], c["sensor"], c["model"], _yes(c["holds"])] for c in claims))


def _gain(g: str, key: str) -> float:
    return float(getattr(PAPER_TABLE3[g], key))


def _os_by(rows: Sequence[Mapping[str, Any]], rig: str) -> dict[str, float]:
    return {r["gain_set"]: float(r["encoder"]["overshoot_pct"]) for r in rows if r["rig"] == rig}


def _force(n: float) -> str:
    return f"{n / 1e6:.2f} MN" if n >= 1e6 else f"{n / 1e3:.1f} kN" if n >= 1e3 else f"{n:.0f} N"


def _step_reasons(st: Mapping[str, Any]) -> list[str]:
    rows = st["rows"]
    claims = st["claims"]
    rigs: Mapping[str, Mapping[str, Any]] = st["rigs"]
    rigid = [n for n, f in rigs.items() if f["mechanics"] == "rigid"]
    flex = [n for n, f in rigs.items() if f["mechanics"] != "rigid"]
    out: list[str] = []
    max_os = max(max(float(r["encoder"]["overshoot_pct"]), float(r["interferometer"]["overshoot_pct"] or 0.0))
                 for r in rows)
    if not all(c["holds"] for c in claims if "overshoots visibly" in c["claim"]):
        text = (f"**No overshoot of the paper's size** (at most {max_os:.2f} % here against 13-69 %). The rigid "
                "control model the paper publishes (Fig. 8, Table 2) with the Table 3 gains and no limits is "
                "linear, and its closed loop does not overshoot for any of the three sets: the continuous Fig. 8 "
                "model gives 0 % for all three (tests/host/test_plant_validation.py)")
        for n in rigid:
            o = max(_os_by(rows, n).values())
            text += (f", and so does `{n}` ({_limits_text(rigs[n])})" if o < 0.005 else
                     f"; `{n}` ({_limits_text(rigs[n])}) overshoots by at most {o:.2f} %")
        text += "."
        for n in flex:
            f = rigs[n]
            od = f["overdamped_x_modes"]
            text += f" The flexible rig `{n}` adds {len(f['modes'])} modes"
            if od:
                text += (f"; those that move the table along X ({_range_hz(od)}) are over-damped, with damping "
                         f"ratios of {min(m['damping_ratio'] for m in od):.2g} and above from {_cx_text(f)} "
                         "(docs/mechanics.md)")
            if rigid:
                mine, ref = _os_by(rows, n), _os_by(rows, rigid[0])
                d = max(mine[g] - ref[g] for g in mine if g in ref)
                text += f"; on the encoder they add at most {d:.2f} percentage points of overshoot to `{rigid[0]}`'s."
            else:
                text += f"; its encoder overshoots by at most {max(_os_by(rows, n).values()):.2f} %."
        text += (" The paper's overshoots must therefore come from what its ADAMS model holds and does not publish "
                 "(its contact and bushing formulation and damping, the flexible bodies' meshes and modal damping, "
                 "solver settings, possibly drive limits or filters); we do not guess them.")
        out.append(text)
    slow = [c for c in claims if "control-model set settles faster" in c["claim"] and not c["holds"]]
    if slow:
        kp = _gain("ga_control_model", "kp")
        tv = _gain("ga_control_model", "tv_s")
        rise = "; ".join(f"`{r['rig']}`: {_ms(float(r['encoder']['rise_time_s']))} ms" for r in rows
                         if r["gain_set"] == "ga_control_model")
        out.append(
            f"**The GA control-model set is the slowest here, not faster than the non-optimised set.** It has the "
            f"lowest position gain of the three, K_p = {kp:g} 1/s, and T_v = {tv:g} s (its speed PI is almost a "
            f"pure P). In a loop without limits the position loop's bandwidth ~K_p sets the approach to the "
            f"target: a 10-90 % rise of about 2.2/K_p = {1e3 * 2.2 / kp:.0f} ms; this model's encoder rise: "
            f"{rise}. Its faster settling in the paper needs the (large) overshoot the paper reports, which this "
            "model does not produce.")
    step_m, t_paper = PAPER["fig16_step"]["step_m"], 0.020
    peaks = {n: [float(r["peak_current_a"]) for r in rows if r["rig"] == n and r["peak_current_a"] is not None]
             for n in rigs}
    free = [n for n in rigs if peaks[n] and not rigs[n]["current_limited"]]
    if free:
        allp = [p for n in free for p in peaks[n]]
        top = max(free, key=lambda n: max(peaks[n]))
        f = rigs[top]
        kf, m = f["thrust_constant_n_a"], f["moving_mass_kg"]
        imin = minimum_current_a(step_m, t_paper, m, kf)
        out.append(
            f"**Nothing limits the current** on {', '.join(f'`{n}`' for n in free)}: the peak currents are "
            f"{_current_a(min(allp))} to {_current_a(max(allp))} (`{top}`: K_F = {kf:g} N/A, up to "
            f"{_force(max(allp) * kf)} on {m:g} kg). A rest-to-rest {step_m:g} m move in the paper's "
            f"{t_paper * 1e3:g} ms needs at least 4 d m / (t^2 K_F) = {imin:.0f} A, so a drive limited below that "
            "saturates on every set. Study 5 shows what a current limit does in this model.")
    for n in rigs:
        f = rigs[n]
        if not peaks[n] or not f["current_limited"]:
            continue
        i_max = f["i_limit_a"]
        imin = minimum_current_a(step_m, t_paper, f["moving_mass_kg"], f["thrust_constant_n_a"])
        at = sum(1 for r in rows if r["rig"] == n and _at_current_limit(r))
        out.append(
            f"**`{n}` limits the current command to {i_max:g} A** (peak currents {min(peaks[n]):.1f} to "
            f"{max(peaks[n]):.1f} A here; {at} of the {len(peaks[n])} sets reach the limit). A rest-to-rest "
            f"{step_m:g} m move in the paper's {t_paper * 1e3:g} ms needs at least 4 d m / (t^2 K_F) = {imin:.0f} A "
            f"on its {f['moving_mass_kg']:g} kg at K_F = {f['thrust_constant_n_a']:g} N/A"
            + (", more than the limit: no gain set can settle that fast on this rig." if imin > i_max else
               ", within the limit."))
    return out


def _sine_reasons(st: Mapping[str, Any], step: Mapping[str, Any] | None) -> list[str]:
    out: list[str] = []
    bad = [c for c in st["claims"] if not c["holds"]]
    if any("overshoots the peak" in c["claim"] for c in bad):
        ratios = [float(r["encoder"]["amplitude_ratio"]) for r in st["rows"]]
        out.append(
            f"**No peak overshoot** where the paper sees one: at 25 Hz the amplitude ratio is "
            f"{min(ratios):.3f} to {max(ratios):.3f} here -- the loops have no resonance peak at that "
            "frequency, the same reason their steps do not overshoot (study 1). The paper's peak overshoots go "
            "with its step overshoots, which come from its unpublished ADAMS model.")
    if any("control-model set responds faster" in c["claim"] or "the fastest" in c["claim"] for c in bad):
        out.append(
            "**The ranking by speed differs**: with a linear loop and no limits the phase lag at 25 Hz is set "
            "mostly by the position gain K_p (Table 3: 208, 91.9 and 340 1/s), so the GA control-model set "
            "lags most and the AGA set least.")
    if any("largest following error" in c["claim"] for c in bad):
        out.append(
            "**The following error ranks by K_p too**: the GA control-model set, with the lowest K_p, has the "
            "largest tracking error here.")
    return out


def _payload_reasons(st: Mapping[str, Any]) -> list[str]:
    out: list[str] = []
    rows = st["rows"]
    facts: Sequence[Mapping[str, Any]] = st["rig_by_payload"]
    f0 = facts[0]
    bad = [c for c in st["claims"] if not c["holds"]]
    kv = _gain(st["gain_set"], "kv")
    bw = [kv * f["thrust_constant_n_a"] / f["moving_mass_kg"] for f in facts]
    kg = ", ".join(format(r["payload_kg"], "g") for r in rows)
    if any("slower" in c["claim"] for c in bad):
        loop = (f"the speed loop's bandwidth K_v K_F / m falls from {bw[0]:.0f} to {bw[-1]:.0f} rad/s as the "
                f"payload grows ({kg} kg) while the position loop's K_p = {_gain(st['gain_set'], 'kp'):g} 1/s "
                "stays; with the AGA gains the cascade is strongly over-damped and a slower inner loop makes it "
                "less so, which speeds the approach.")
        enc = [r["encoder"] for r in rows]
        rise = [float(e["rise_time_s"]) for e in enc]
        ts = [float(e["settling_time_s"]) for e in enc]
        times = f"encoder rise {' / '.join(_ms(v) for v in rise)} ms, settling {' / '.join(_ms(v) for v in ts)} ms"
        if not any(e["settled"] for e in enc):
            head = (f"**The step does not settle within the {st['test']['duration_s'] * 1e3:g} ms test at any "
                    f"payload** ({times}), so the times cannot grow.")
        elif rise[-1] < rise[0] and ts[-1] < ts[0]:
            head = f"**The response gets faster, not slower, with more payload** ({times})."
        else:
            head = f"**The response does not get steadily slower with more payload** ({times})."
        if not f0["current_limited"]:
            out.append(
                head + " Without a current limit " + loop
                + " A drive that saturates behaves the other way: with a current limit the acceleration is at "
                "most K_F i_max / m, so a heavier slide is slower.")
        else:
            i_max = f0["i_limit_a"]
            pk = [r["peak_current_a"] for r in rows]
            at = [format(r["payload_kg"], "g") for r in rows if _at_current_limit(r)]
            out.append(
                head + f" `{st['rig']}` limits the current command to {i_max:g} A (peak currents "
                + " / ".join("-" if p is None else f"{float(p):.1f}" for p in pk) + f" A at {kg} kg; "
                + (f"the limit is reached at {', '.join(at)} kg" if at else "the limit is not reached")
                + "), so the acceleration is at most K_F i_max / m; below the limit " + loop)
    lim = st.get("limited")
    if lim:
        lc = lim["claims"]

        def names(cs: Sequence[Mapping[str, Any]]) -> str:
            return "; ".join(f"{c['claim'].split(': ', 1)[-1]} ({c['sensor']}: {c['model']})" for c in cs) or "none"

        out.append(
            f"**With a {lim['i_limit_a']:g} A current-command limit** (a sensitivity check, not part of the "
            f"paper's published model, not counted in the verdicts; table below) "
            f"{sum(1 for c in lc if c['holds'])} of the {len(lc)} payload checks hold. Hold: "
            + names([c for c in lc if c["holds"]]) + ". Do not hold: " + names([c for c in lc if not c["holds"]])
            + ".")
    vib = [c for c in st["claims"] if "vibration" in c["claim"]]
    if any(not c["holds"] for c in vib):
        ok = [c for c in vib if c["holds"]]
        text = ("**Vibration** in this model is small and its measures "
                + ("do not agree on a trend" if ok else "do not grow with the payload")
                + (": " + "; ".join(f"{c['claim'].split(': ', 1)[-1]} ({c['sensor']}): yes" for c in ok) if ok else "")
                + "; " + "; ".join(f"{c['claim'].split(': ', 1)[-1]} ({c['sensor']}): no" for c in vib if not c["holds"])
                + ".")
        if all(f["overdamped_x_modes"] for f in facts):
            od = [m for f in facts for m in f["overdamped_x_modes"]]
            text += (f" The modes that move the table along X ({_range_hz(od)}) are over-damped by {_cx_text(f0)} "
                     f"(damping ratio {min(m['damping_ratio'] for m in od):.2g} and above, docs/mechanics.md), so "
                     "the encoder hardly rings.")
        rings = [f["ringing_mode"] for f in facts]
        if all(m is not None for m in rings):
            fr = [float(m["frequency_hz"]) for m in rings]
            zs = [float(m["damping_ratio"]) for m in rings]
            kind = "pitch of the table" if all(f["pitch"] for f in facts) else "table mode"
            z_m = f0["mirror_z_m"]
            abbe = f"its {z_m * 1e3:g} mm Abbe offset" if z_m is not None else "its Abbe offset"
            text += (f" What rings most in interferometer - encoder is the {_range_hz(rings)} {kind} (damping "
                     f"ratio {min(zs):.2g}" + (f" to {max(zs):.2g}" if f"{min(zs):.2g}" != f"{max(zs):.2g}" else "")
                     + f"), seen by the mirror through {abbe} (the decaying oscillation of interferometer - "
                     "encoder in the figure).")
            rel = [float(r["vibration"]["relative_pp_m"]) for r in rows]
            change = 100.0 * (rel[-1] / rel[0] - 1.0) if rel and rel[0] > 0.0 else math.nan
            steady = (max(fr) - min(fr)) <= 0.01 * min(fr)
            text += (f" Its frequency {'hardly changes' if steady else 'moves'} with the payload "
                     f"({' / '.join(f'{x:.1f}' for x in fr)} Hz at {kg} kg)")
            if steady and change > 0.0:
                text += ", so it grows only with the larger inertial force of the heavier slide"
            if math.isfinite(change):
                text += (f"; the interferometer - encoder peak-to-peak changes by {change:+.1f} % from "
                         f"{rows[0]['payload_kg']:g} to {rows[-1]['payload_kg']:g} kg")
            text += "."
        out.append(text)
    return out


def _opt_reasons(o: Mapping[str, Any]) -> list[str]:
    out: list[str] = []
    st = o["stats"]
    f = o["rig_facts"]
    rig = o["evaluator"]["rig"]
    lo, hi = o["kp_range"]
    med_lo, med_hi = min(s["median"] for s in st.values()), max(s["median"] for s in st.values())
    kps = ", ".join(f"{a}: median K_p {s['median_best_gains']['kp']:.0f} 1/s" for a, s in st.items()
                    if s.get("median_best_gains"))
    paper_f = PAPER["aga_vs_ga"]["mean_best_fitness"].values()
    same = 0.5 * min(paper_f) <= med_lo and med_hi <= 2.0 * max(paper_f)
    text = (f"**The fitness scale {'is close to' if same else 'differs from'} the paper's.** The paper's mean best "
            f"fitness of about 17-18 means IAE + t_u of about 0.055 s. Here the Table 3 AGA gains score "
            f"F = {o['table3_fitness']['aga_rigid_flexible']:.4g} on {rig}, and the optimisers find "
            f"F = {med_lo:.4g} to {med_hi:.4g} (medians)")
    if not f["current_limited"] and not f["voltage_limited"]:
        text += (f": without current or voltage limits on `{rig}` a stiffer position loop always settles faster, "
                 f"so the search drives K_p up towards the top of its range ({kps}; range {lo:g}-{hi:g} 1/s, "
                 "docs/tuning.md), with the current unbounded.")
    else:
        text += (f", on `{rig}` with {_limits_text(f)} ({kps}; K_p range {lo:g}-{hi:g} 1/s, docs/tuning.md).")
    text += (" The two studies agree only in their question -- does the adaptive GA beat the traditional one at "
             "the same budget -- not in their numbers; the paper does not give its population, generation count "
             "or gene ranges, so its budget cannot be matched.")
    out.append(text)
    bad = [c for c in o["claims"] if not c["holds"] or not c.get("significant", True)]
    if bad:
        out.append(
            "**Where the AGA is not better, or not significantly**: the paper reports means only (no spread, no "
            "test), over 100 runs; a 9 % difference of means can be within the run-to-run spread. Run "
            "`feedrig reproduce --seeds 100` for the paper's run count.")
    return out



def _limit_text(cl: Mapping[str, Any]) -> str:
    rows = cl["rows"]
    lims = list(cl["limits_a"])
    head = ["i_limit_a [A]"] + [f"{GAIN_LABELS[g]}: settling [ms] / overshoot [%] / peak [A]" for g in GAIN_SETS]
    body = []
    for lim in lims:
        cells = ["none" if not math.isfinite(lim) else f"{lim:g}"]
        for g in GAIN_SETS:
            r = next(x for x in rows if x["gain_set"] == g and x["i_limit_a"] == lim)
            e = r["encoder"]
            cells.append(f"{_f(e['settling_time_s'], '.1f', 1e3)} / {_f(e['overshoot_pct'], '.2f')} / "
                         f"{_f(r['peak_current_a'], '.0f')}")
        body.append(cells)
    return _table(head, body)


def render_report(res: Mapping[str, Any]) -> str:
    """report.md of a reproduction run."""
    st = res["studies"]
    cfg = res["config"]
    run = res.get("run", {})
    claims = res["claims"]
    L: list[str] = []
    w = L.append
    w("# feedrig reproduce: the paper's studies on this model\n")
    w(f"Paper: {PAPER['source']}. Its figures come from its {PAPER['model']}; this report sets the "
      "project's own figures beside them.\n")
    rigs = st["step"]["rigs"]
    w("**No parameter of any rig was tuned to match the paper.** The rigs: "
      + "; ".join(f"`{n}` ({f['mechanics']} mechanics, {_limits_text(f)}"
                  + (f": \"{f['description']}\"" if f["description"] else "") + ")" for n, f in rigs.items())
      + ". Every verdict below is computed from the numbers by the rule stated with it.\n")
    w(f"Command: `{run.get('command', 'feedrig reproduce')}`"
      f"{' (--quick: tiny study sizes, for tests)' if cfg.get('quick') else ''}; "
      f"run time {res['timing_s']['total']:.0f} s; versions "
      + ", ".join(f"{k} {v}" for k, v in (run.get("versions") or {}).items()) + ".\n")
    n_dis = res["summary"]["disagree"]
    w(f"**Summary: {res['summary']['hold']} of the {res['summary']['claims']} checks of the paper's statements "
      f"hold in this model, {n_dis} do not** (a statement is checked once per rig and sensor):\n")
    w(_table(["study", "checks", "hold", "do not hold", "what holds"], (
        [k, v["claims"], v["hold"], v["claims"] - v["hold"],
         "; ".join(sorted({c["claim"] for c in claims if c["study"] == k and c["holds"]})) or "none"]
        for k, v in res["summary"]["by_study"].items())))
    w("Each study lists its checks with the reasons for the disagreements after them.\n")

    # 1
    s1 = st["step"]
    w("## 1. Step responses of the Table 3 gain sets (Fig. 16)\n")
    w(f"A {s1['test']['amplitude_m'] * 1e3:g} mm step recorded for {s1['test']['duration_s'] * 1e3:g} ms from "
      "rest. Settling time: first entry into the 2 % band after which the response stays in it to the end of "
      "the test (the test length if it never settles); overshoot: 100 max(0, max(y - r_final)/A). The paper "
      "reports one displacement; we give the encoder (the feedback, under the table) and the interferometer "
      "(the mirror at the table's end face).\n")
    head = ["rig", "gain set", "settling enc / ifm [ms]", "paper settling [ms]", "overshoot enc / ifm [%]",
            "paper overshoot [%]", "rise enc [ms]", "fitness F (enc)", "peak current [A]"]
    body = []
    for r in s1["rows"]:
        e, i = r["encoder"], r["interferometer"]
        body.append([r["rig"], GAIN_LABELS[r["gain_set"]],
                     f"{_f(e['settling_time_s'], '.1f', 1e3)} / {_f(i['settling_time_s'], '.1f', 1e3)}",
                     _f(r["paper"]["settling_time_s"], ".0f", 1e3),
                     f"{_f(e['overshoot_pct'], '.2f')} / {_f(i['overshoot_pct'], '.2f')}",
                     _f(r["paper"]["overshoot_pct"], ".0f"), _f(e["rise_time_s"], ".1f", 1e3),
                     _f(e["fitness"], ".4g"), _f(r["peak_current_a"], ".0f")])
    w(_table(head, body))
    w(f"Note: {PAPER['fig16_step']['note']}.\n")
    w(f"![Fig. 16 on this model]({res['figures']['step']})\n")
    w("Statements of the paper, checked:\n")
    w(_claims_table(s1["claims"]))
    for t in _step_reasons(s1):
        w(t + "\n")

    # 2
    s2 = st["sine"]
    w("## 2. Sine tracking, 25 Hz, 50 mm (Fig. 18)\n")
    w(f"Reference {s2['test']['amplitude_m'] * 1e3:g} mm sin(2 pi {s2['test']['frequency_hz']:g} Hz t) from "
      f"rest, recorded for {s2['test']['duration_s'] * 1e3:g} ms. The first period is a settle-in; amplitude "
      "ratio and phase lag come from a least-squares sine fit over the whole periods after it, the peak "
      "tracking error is max |r - y| there. *Peak overshoot*: the largest |y| over the whole test against "
      f"the amplitude, 100 (max|y|/A - 1); it *overshoots* when max|y| > (1 + {PEAK_TOL:g}) A (the window "
      "after the settle-in is also given in sine.csv).\n")
    head = ["rig", "gain set", "amplitude ratio", "phase lag [deg]", "delay [ms]", "peak tracking error [mm]",
            "peak vs amplitude [%]", "overshoots the peak", "peak current [A]"]
    body = []
    for r in s2["rows"]:
        e = r["encoder"]
        body.append([r["rig"], GAIN_LABELS[r["gain_set"]], _f(e["amplitude_ratio"], ".3f"),
                     _f(e["phase_lag_deg"], ".1f"), _f(e["delay_s"], ".2f", 1e3),
                     _f(e["peak_tracking_error_m"], ".2f", 1e3), _f(e["peak_overshoot_pct"], "+.2f"),
                     "yes" if e["peak_overshoots"] else "no", _f(r["peak_current_a"], ".0f")])
    w("Encoder (the interferometer's figures are in sine.csv and results.json):\n")
    w(_table(head, body))
    w("The paper: " + "; ".join(PAPER["fig18_sine"]["statements"]) + ".\n")
    w(f"![Fig. 18 on this model]({res['figures']['sine']})\n")
    w(_claims_table(s2["claims"]))
    for t in _sine_reasons(s2, s1):
        w(t + "\n")

    # 3
    s3 = st["payload"]
    w("## 3. Payload 0, 10, 20 kg with the AGA gains (Figs. 20/21)\n")
    w(f"The AGA rigid-flexible gains on `{s3['rig']}`, {s3['test']['amplitude_m'] * 1e3:g} mm steps, the payload "
      "a point mass at the table centre (the mechanics are rebuilt for each payload). The paper: "
      f"\"{PAPER['fig20_payload']['statement']}\".\n")
    w("Definitions: *slower* = a longer 10-90 % rise time and a longer 2 % settling time, each strictly growing "
      "from 0 to 10 to 20 kg, on the encoder and on the interferometer. *Vibration* = (a) on each sensor, the "
      "peak-to-peak of its reading from its first overshoot peak (the first sample after it has passed the "
      "target at which it moves back) to the end, 0 when it never passes the target; (b) the peak-to-peak of interferometer - "
      "encoder over the whole test (the table's deformation and pitch between read head and mirror, zero "
      "for a rigid body), and (c) the same after the encoder has settled. More vibration = strictly growing.\n")
    head = ["payload [kg]", "rise enc / ifm [ms]", "settling enc / ifm [ms]", "overshoot enc / ifm [%]",
            "oscillation p-p enc / ifm [um]", "ifm - enc p-p [um]", "ifm - enc p-p after settling [um]",
            "peak current [A]"]

    def prow(r: Mapping[str, Any]) -> list[str]:
        e, i, v = r["encoder"], r["interferometer"], r["vibration"]
        return [f"{r['payload_kg']:g}", f"{_f(e['rise_time_s'], '.2f', 1e3)} / {_f(i['rise_time_s'], '.2f', 1e3)}",
                f"{_f(e['settling_time_s'], '.2f', 1e3)} / {_f(i['settling_time_s'], '.2f', 1e3)}",
                f"{_f(e['overshoot_pct'], '.3f')} / {_f(i['overshoot_pct'], '.3f')}",
                f"{_f(v['oscillation_pp_m']['encoder'], '.1f', 1e6)} / "
                f"{_f(v['oscillation_pp_m']['interferometer'], '.1f', 1e6)}",
                _f(v["relative_pp_m"], ".1f", 1e6), _f(v["relative_residual_pp_m"], ".2f", 1e6),
                _f(r["peak_current_a"], ".0f")]

    w(_table(head, (prow(r) for r in s3["rows"])))
    w(f"![Fig. 20 on this model]({res['figures']['payload']})\n")
    w(_claims_table([c for c in s3["claims"] if c["sensor"] in ("encoder", "interferometer")]))
    w(_claims_table([c for c in s3["claims"] if c["sensor"] not in ("encoder", "interferometer")]))
    for t in _payload_reasons(s3):
        w(t + "\n")
    if s3.get("limited"):
        w(f"Sensitivity, with a {s3['limited']['i_limit_a']:g} A current-command limit (not counted):\n")
        w(_table(head, (prow(r) for r in s3["limited"]["rows"])))

    # 4
    o = st["optimisers"]
    w("## 4. AGA against the traditional GA, with CMA-ES and DE (Fig. 15)\n")
    ev = o["evaluator"]
    w(f"Every algorithm runs {len(o['seeds'])} times (seeds {o['seeds'][0]} to {o['seeds'][-1]}) with the same "
      f"budget of **{o['budget']} evaluations** ({o['population']} x ({o['generations_equivalent']} + 1), the "
      f"worst case of a {o['population']}-member GA over {o['generations_equivalent']} generations; the "
      "generation limit is set so that it never binds first), on the tuner's `RigEvaluator`: "
      f"`{ev['rig']}`, a {ev['amplitude_m'] * 1e3:g} mm step for {ev['duration_s'] * 1e3:g} ms, the paper's "
      "fitness F (Eq. 5) on the encoder, F = 0 on a fault, the default gene ranges of docs/tuning.md, "
      f"{o['evaluator']['workers']} worker process(es) (each run is a pure function of its algorithm and "
      f"seed, so the numbers do not depend on the worker count). Populations: GA and both AGAs "
      f"{o['population']}, DE {o['de_members']} members, CMA-ES lambda {o['cmaes_population']}. *aga* is the "
      "AGA with its adaptive rates as printed, *aga-prose* as the prose describes them (docs/tuning.md). "
      f"The paper: 100 runs, mean best fitness {PAPER['aga_vs_ga']['mean_best_fitness']['aga']} (adaptive) vs "
      f"{PAPER['aga_vs_ga']['mean_best_fitness']['ga']} (traditional); {PAPER['aga_vs_ga']['note']}.\n")
    reach = o["reach_fitness"]
    t3 = o["table3_fitness"]["aga_rigid_flexible"]
    head = ["algorithm", "mean", "std", "median", "min", "max", f"runs reaching F >= {reach:.4g}",
            f"runs reaching F >= {t3:.4g} (Table 3 AGA)", "p vs GA (two-sided)", "mean evaluations"]
    body = []
    for a in o["algorithms"]:
        s = o["stats"][a]
        p = s["p_value_vs_first"]
        body.append([ALG_LABELS[a], _f(s["mean"], ".4g"), _f(s["std"], ".3g"), _f(s["median"], ".4g"),
                     _f(s["min"], ".4g"), _f(s["max"], ".4g"), f"{s['reached']}/{s['runs']}",
                     f"{s['reached_table3_aga']}/{s['runs']}", "-" if p is None else _f(p, ".3g"),
                     _f(s["mean_evaluations"], ".0f")])
    body.append(["paper: adaptive / traditional GA", f"{PAPER['aga_vs_ga']['mean_best_fitness']['aga']} / "
                 f"{PAPER['aga_vs_ga']['mean_best_fitness']['ga']}", "-", "-", "-", "-", "-", "-", "-", "-"])
    w(_table(head, body))
    w(f"Reach fitness: {o['reach_rule']} ({reach:.4g}). Mann-Whitney U tests (scipy.stats.mannwhitneyu): "
      + "; ".join(f"{k}: p = {v['p_two_sided']:.3g} two-sided, {v['p_greater']:.3g} one-sided (first greater)"
                  for k, v in o["rank_tests"].items()) + ". Table 3 gain sets on this evaluator: "
      + ", ".join(f"{GAIN_LABELS[g]} F = {f:.4g}" for g, f in o["table3_fitness"].items()) + ".\n")
    w(f"![Fig. 15 on this model]({res['figures']['optimisers']})\n")
    w("Left: the median run of each algorithm (the run whose best fitness is the median, the lower middle one "
      "for an even count), best-so-far fitness (solid) and, for the GAs, the population mean (dotted), against "
      "the evaluations. Right: the best fitness of every run.\n")
    w(_claims_table(o["claims"]))
    for t in _opt_reasons(o):
        w(t + "\n")

    # 5
    cl = st["current_limit"]
    clf = cl["rig_facts"]
    w("## 5. Sensitivity: a current limit (not a fit)\n")
    w(f"Study 1's steps on `{cl['rig']}` with the firmware's current-command limit `i_limit_a` set to each "
      "value ("
      + (f"the rig's own limit is {clf['i_limit_a']:g} A; none lifts it" if clf["current_limited"] else
         "none is the rig as it is")
      + "). Not part of the paper's published model, not counted in the verdicts: "
      "it shows whether the missing limits could explain the differences.\n")
    w(_limit_text(cl))
    w(f"![current limit]({res['figures']['current_limit']})\n")
    os_max = max(float(r["encoder"]["overshoot_pct"]) for r in cl["rows"])
    lim_os = [float(r["encoder"]["overshoot_pct"]) for r in (st["payload"].get("limited") or {}).get("rows", [])]
    w(f"At the rig's own payload a current limit slows every set (the acceleration is bounded) but the "
      f"overshoot stays at most {os_max:.2f} % (the firmware's PI anti-windup): "
      + ("the missing limits explain the kiloampere currents and part of the speed"
         if not clf["current_limited"] else "a current limit explains part of the speed")
      + ", not the paper's overshoots of 13-69 % on the unloaded axis."
      + (f" With a payload they do add overshoot: study 3's {st['payload']['limited']['i_limit_a']:g} A repeat "
         f"overshoots by {' / '.join(f'{v:.2f}' for v in lim_os)} % at "
         f"{' / '.join(format(r['payload_kg'], 'g') for r in st['payload']['limited']['rows'])} kg."
         if lim_os and max(lim_os) > os_max + 0.01 else "") + "\n")

    # files
    w("## Files\n")
    w("`results.json` (everything above, with the paper's figures beside ours under each row's `paper` and "
      "under `paper`), `run.json` (configuration, seed, versions), `optimiser_runs.json` (every run with its "
      "history), CSV: " + ", ".join(f"`{f}`" for f in res["files"] if f.endswith(".csv")) + "; step and sine "
      "traces under `traces/`; figures: " + ", ".join(f"`{f}`" for f in res["figures"].values()) + ".\n")
    w("Configuration: " + ", ".join(f"{k} = {v}" for k, v in cfg.items()) + ".\n")
    return "\n".join(L)
