"""The report (report.md): :data:`TEMPLATE`, the document's text with its fields
(``templates/report.md.in``, package data), filled in by :func:`report_fields` with the run's
numbers and tables, and the reasons given where the model disagrees with the paper (their
sentences depend on the numbers: which claims fail, which limits the rig has)."""

from __future__ import annotations

import math
from importlib import resources
from string import Template
from typing import Any, Iterable, Mapping, Sequence

from feedrig.metrics import PEAK_TOL
from feedrig.optim.space import PAPER_TABLE3
from feedrig.reproduce.claims import ms_text
from feedrig.reproduce.facts import minimum_current_a
from feedrig.reproduce.paper import ALG_LABELS, GAIN_LABELS, GAIN_SETS, PAPER

__all__ = ["TEMPLATE", "render_report", "report_fields", "step_reasons", "sine_reasons", "payload_reasons",
           "optimiser_reasons"]

#: report.md with ``${field}`` placeholders; a field holding paragraphs of a variable count
#: (the reasons) starts its line and brings its own blank lines
TEMPLATE = Template(resources.files("feedrig.reproduce").joinpath("templates/report.md.in").read_text())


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


def step_reasons(st: Mapping[str, Any]) -> list[str]:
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
        rise = "; ".join(f"`{r['rig']}`: {ms_text(float(r['encoder']['rise_time_s']))} ms" for r in rows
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


def sine_reasons(st: Mapping[str, Any], step: Mapping[str, Any] | None) -> list[str]:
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


def payload_reasons(st: Mapping[str, Any]) -> list[str]:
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
        times = f"encoder rise {' / '.join(ms_text(v) for v in rise)} ms, settling {' / '.join(ms_text(v) for v in ts)} ms"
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


def optimiser_reasons(o: Mapping[str, Any]) -> list[str]:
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


def render_report(res: Mapping[str, Any]) -> str:
    """report.md of a reproduction run: :data:`TEMPLATE` (``templates/report.md.in``) filled in
    with the run's numbers, tables and the reasons the numbers call for."""
    return TEMPLATE.substitute(report_fields(res))


def _chunks(texts: Iterable[str]) -> str:
    """Paragraphs of a variable count, each followed by a blank line."""
    return "".join(t + "\n\n" for t in texts)


def report_fields(res: Mapping[str, Any]) -> dict[str, str]:
    """The template's fields of a reproduction run's results."""
    st = res["studies"]
    cfg = res["config"]
    run = res.get("run", {})
    claims = res["claims"]
    rigs = st["step"]["rigs"]
    s1, s2, s3, o, cl = st["step"], st["sine"], st["payload"], st["optimisers"], st["current_limit"]
    d: dict[str, str] = {
        "paper_source": PAPER["source"], "paper_model": PAPER["model"],
        "rigs": "; ".join(f"`{n}` ({f['mechanics']} mechanics, {_limits_text(f)}"
                          + (f": \"{f['description']}\"" if f["description"] else "") + ")" for n, f in rigs.items()),
        "command": str(run.get("command", "feedrig reproduce")),
        "quick_note": " (--quick: tiny study sizes, for tests)" if cfg.get("quick") else "",
        "run_time_s": f"{res['timing_s']['total']:.0f}",
        "versions": ", ".join(f"{k} {v}" for k, v in (run.get("versions") or {}).items()),
        "hold": str(res["summary"]["hold"]), "checks": str(res["summary"]["claims"]),
        "disagree": str(res["summary"]["disagree"]),
        "summary_table": _table(["study", "checks", "hold", "do not hold", "what holds"], (
            [k, v["claims"], v["hold"], v["claims"] - v["hold"],
             "; ".join(sorted({c["claim"] for c in claims if c["study"] == k and c["holds"]})) or "none"]
            for k, v in res["summary"]["by_study"].items())),
    }
    # 1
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
    d.update(step_mm=f"{s1['test']['amplitude_m'] * 1e3:g}", step_ms=f"{s1['test']['duration_s'] * 1e3:g}",
             step_table=_table(head, body), step_note=PAPER["fig16_step"]["note"],
             step_figure=res["figures"]["step"], step_claims=_claims_table(s1["claims"]),
             step_reasons=_chunks(step_reasons(s1)))
    # 2
    head = ["rig", "gain set", "amplitude ratio", "phase lag [deg]", "delay [ms]", "peak tracking error [mm]",
            "peak vs amplitude [%]", "overshoots the peak", "peak current [A]"]
    body = []
    for r in s2["rows"]:
        e = r["encoder"]
        body.append([r["rig"], GAIN_LABELS[r["gain_set"]], _f(e["amplitude_ratio"], ".3f"),
                     _f(e["phase_lag_deg"], ".1f"), _f(e["delay_s"], ".2f", 1e3),
                     _f(e["peak_tracking_error_m"], ".2f", 1e3), _f(e["peak_overshoot_pct"], "+.2f"),
                     "yes" if e["peak_overshoots"] else "no", _f(r["peak_current_a"], ".0f")])
    d.update(sine_mm=f"{s2['test']['amplitude_m'] * 1e3:g}", sine_hz=f"{s2['test']['frequency_hz']:g}",
             sine_ms=f"{s2['test']['duration_s'] * 1e3:g}", peak_tol=f"{PEAK_TOL:g}", sine_table=_table(head, body),
             sine_statements="; ".join(PAPER["fig18_sine"]["statements"]), sine_figure=res["figures"]["sine"],
             sine_claims=_claims_table(s2["claims"]), sine_reasons=_chunks(sine_reasons(s2, s1)))
    # 3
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

    limited = ""
    if s3.get("limited"):
        limited = (f"Sensitivity, with a {s3['limited']['i_limit_a']:g} A current-command limit (not counted):\n\n"
                   + _table(head, (prow(r) for r in s3["limited"]["rows"])) + "\n")
    d.update(payload_rig=str(s3["rig"]), payload_mm=f"{s3['test']['amplitude_m'] * 1e3:g}",
             payload_statement=PAPER["fig20_payload"]["statement"],
             payload_table=_table(head, (prow(r) for r in s3["rows"])), payload_figure=res["figures"]["payload"],
             payload_claims_sensors=_claims_table([c for c in s3["claims"] if c["sensor"] in ("encoder", "interferometer")]),
             payload_claims_relative=_claims_table([c for c in s3["claims"]
                                                    if c["sensor"] not in ("encoder", "interferometer")]),
             payload_reasons=_chunks(payload_reasons(s3)), payload_limited=limited)
    # 4
    ev = o["evaluator"]
    reach = o["reach_fitness"]
    t3 = o["table3_fitness"]["aga_rigid_flexible"]
    head = ["algorithm", "mean", "std", "median", "min", "max", f"runs reaching F >= {reach:.4g}",
            f"runs reaching F >= {t3:.4g} (Table 3 AGA)", "p vs GA (two-sided)", "mean evaluations"]
    body = []
    for a in o["algorithms"]:
        s = o["stats"][a]
        p = s["p_value_vs_first"]
        body.append([ALG_LABELS.get(a, a), _f(s["mean"], ".4g"), _f(s["std"], ".3g"), _f(s["median"], ".4g"),
                     _f(s["min"], ".4g"), _f(s["max"], ".4g"), f"{s['reached']}/{s['runs']}",
                     f"{s['reached_table3_aga']}/{s['runs']}", "-" if p is None else _f(p, ".3g"),
                     _f(s["mean_evaluations"], ".0f")])
    paper_best = PAPER["aga_vs_ga"]["mean_best_fitness"]
    body.append(["paper: adaptive / traditional GA", f"{paper_best['aga']} / {paper_best['ga']}",
                 "-", "-", "-", "-", "-", "-", "-", "-"])
    d.update(opt_runs=str(len(o["seeds"])), opt_seed_first=str(o["seeds"][0]), opt_seed_last=str(o["seeds"][-1]),
             opt_budget=str(o["budget"]), opt_population=str(o["population"]),
             opt_generations=str(o["generations_equivalent"]), ev_rig=str(ev["rig"]),
             ev_mm=f"{ev['amplitude_m'] * 1e3:g}", ev_ms=f"{ev['duration_s'] * 1e3:g}",
             ev_workers=str(ev["workers"]), opt_de_members=str(o["de_members"]),
             opt_cmaes_population=str(o["cmaes_population"]), paper_aga=str(paper_best["aga"]),
             paper_ga=str(paper_best["ga"]), paper_aga_note=PAPER["aga_vs_ga"]["note"],
             opt_table=_table(head, body), reach_rule=str(o["reach_rule"]), reach=f"{reach:.4g}",
             rank_tests="; ".join(f"{k}: p = {v['p_two_sided']:.3g} two-sided, {v['p_greater']:.3g} one-sided "
                                  "(first greater)" for k, v in o["rank_tests"].items()),
             table3_fitness=", ".join(f"{GAIN_LABELS[g]} F = {f:.4g}" for g, f in o["table3_fitness"].items()),
             opt_figure=res["figures"]["optimisers"], opt_claims=_claims_table(o["claims"]),
             opt_reasons=_chunks(optimiser_reasons(o)))
    # 5
    clf = cl["rig_facts"]
    os_max = max(float(r["encoder"]["overshoot_pct"]) for r in cl["rows"])
    lim_os = [float(r["encoder"]["overshoot_pct"]) for r in (s3.get("limited") or {}).get("rows", [])]
    d.update(limit_rig=str(cl["rig"]),
             limit_own=(f"the rig's own limit is {clf['i_limit_a']:g} A; none lifts it" if clf["current_limited"]
                        else "none is the rig as it is"),
             limit_table=_limit_text(cl), limit_figure=res["figures"]["current_limit"],
             limit_max_overshoot=f"{os_max:.2f}",
             limit_explains=("the missing limits explain the kiloampere currents and part of the speed"
                             if not clf["current_limited"] else "a current limit explains part of the speed"),
             limit_payload=(f" With a payload they do add overshoot: study 3's {s3['limited']['i_limit_a']:g} A "
                            f"repeat overshoots by {' / '.join(f'{v:.2f}' for v in lim_os)} % at "
                            f"{' / '.join(format(r['payload_kg'], 'g') for r in s3['limited']['rows'])} kg."
                            if lim_os and max(lim_os) > os_max + 0.01 else ""))
    # files
    d.update(csv_files=", ".join(f"`{f}`" for f in res["files"] if f.endswith(".csv")),
             figure_files=", ".join(f"`{f}`" for f in res["figures"].values()),
             configuration=", ".join(f"{k} = {v}" for k, v in cfg.items()))
    return d
