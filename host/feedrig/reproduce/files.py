"""The report folder's data files: the CSV tables of every study (JSON: :func:`feedrig.jsonout.write_json`)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from feedrig.jsonout import write_json
from feedrig.reproduce.studies import median_run

__all__ = ["write_json", "write_csvs"]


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


def write_csvs(out: Path, res: Mapping[str, Any]) -> list[str]:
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
            r = median_run(o["runs"], a)
            for g, e, b, m in r["history"]:
                conv.append({"algorithm": a, "seed": r["seed"], "generation": g, "evaluations": e,
                             "best_fitness": b, "mean_fitness": m})
        put("convergence_median_run.csv", conv)
    claims = [c for c in res["claims"]]
    put("claims.csv", [{k: c.get(k) for k in ("study", "rig", "sensor", "claim", "holds", "model")} for c in claims])
    return files
