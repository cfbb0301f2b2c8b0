"""The paper's statements, each checked on the model's numbers by a stated rule: one list of
claims per study (``holds``, the numbers in ``model``)."""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from feedrig.reproduce.paper import ALG_LABELS, GAIN_SETS, OVERSHOOT_FLOOR_PCT

__all__ = ["step_claims", "sine_claims", "payload_claims", "optimiser_claims", "monotone_up", "unique", "by_rig",
           "ms_text"]


def monotone_up(vals: Sequence[float | None]) -> bool:
    v = [x for x in vals]
    if any(x is None or not math.isfinite(float(x)) for x in v):
        return False
    return all(float(b) > float(a) for a, b in zip(v, v[1:]))




def unique(xs: Iterable[str]) -> list[str]:
    out: list[str] = []
    for x in xs:
        if x not in out:
            out.append(x)
    return out


def by_rig(rows: Sequence[Mapping[str, Any]], rig: str) -> dict[str, Mapping[str, Any]]:
    return {r["gain_set"]: r for r in rows if r["rig"] == rig}


def step_claims(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The paper's Fig. 16 statements checked on each rig and sensor."""
    out: list[dict[str, Any]] = []
    for rig in unique(r["rig"] for r in rows):
        b = by_rig(rows, rig)
        for sensor in ("encoder", "interferometer"):
            ts = {g: float(b[g][sensor]["settling_time_s"]) for g in GAIN_SETS}
            os_ = {g: float(b[g][sensor]["overshoot_pct"]) for g in GAIN_SETS}
            base = {"study": "step", "rig": rig, "sensor": sensor}
            out += [
                dict(base, claim="the AGA rigid-flexible set settles fastest (0.020 s vs 0.027 and 0.035 s)",
                     holds=ts["aga_rigid_flexible"] < min(ts["non_optimized"], ts["ga_control_model"]),
                     model=f"settling {ms_text(ts['non_optimized'])} / {ms_text(ts['ga_control_model'])} / "
                           f"{ms_text(ts['aga_rigid_flexible'])} ms"),
                dict(base, claim="the GA control-model set settles faster than the non-optimised set "
                                 "(0.027 s vs 0.035 s)",
                     holds=ts["ga_control_model"] < ts["non_optimized"],
                     model=f"{ms_text(ts['ga_control_model'])} vs {ms_text(ts['non_optimized'])} ms"),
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


def ms_text(s: float) -> str:
    return f"{1e3 * s:.1f}"



def sine_claims(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for rig in unique(r["rig"] for r in rows):
        b = by_rig(rows, rig)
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
                 holds=monotone_up(rise), model="rise " + " / ".join(ms_text(v) for v in rise) + f" ms at {kg}"),
            dict(base, claim="slower with more payload: the 2 % settling time grows",
                 holds=monotone_up(ts), model="settling " + " / ".join(ms_text(v) for v in ts) + f" ms at {kg}"),
            dict(base, claim="more vibration with more payload: the oscillation about the target from the first overshoot peak grows",
                 holds=monotone_up(osc), model="oscillation p-p " + " / ".join(f"{1e6 * v:.1f}" for v in osc) + " um"),
        ]
    rel = [float(r["vibration"]["relative_pp_m"]) for r in rows]
    rres = [r["vibration"]["relative_residual_pp_m"] for r in rows]
    rig = rows[0]["rig"] if rows else ""
    out += [{"study": "payload", "rig": rig, "sensor": "interferometer - encoder",
             "claim": "more vibration with more payload: the peak-to-peak of interferometer - encoder grows",
             "holds": monotone_up(rel), "model": "relative p-p " + " / ".join(f"{1e6 * v:.1f}" for v in rel) + " um"},
            {"study": "payload", "rig": rig, "sensor": "interferometer - encoder",
             "claim": "more vibration with more payload: interferometer - encoder after the encoder settled grows",
             "holds": monotone_up(rres),
             "model": "residual relative p-p " + " / ".join("-" if v is None else f"{1e6 * v:.2f}" for v in rres)
                      + " um"}]
    return out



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


