"""The whole run: every study in turn, its figure and traces, then the report folder; an
interrupt saves what is finished."""

from __future__ import annotations

import signal
import sys
import time
from dataclasses import fields
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Mapping

from feedrig.optimisers import algorithm_label
from feedrig.reproduce.config import ReproduceConfig
from feedrig.reproduce.figures import plot_convergence, plot_current_limit, plot_payloads, plot_sines, plot_steps
from feedrig.reproduce.files import write_csvs, write_json
from feedrig.reproduce.paper import PAPER
from feedrig.reproduce.report import render_report
from feedrig.reproduce.studies import (study_current_limit, study_optimisers, study_payload, study_sine,
                                       study_step)

__all__ = ["reproduce", "ReproduceInterrupted", "stderr_progress"]

# ---- the studies in order: (key, progress line, figure file) ---------------------------------------------

STUDIES: tuple[tuple[str, Callable[[ReproduceConfig], str], str], ...] = (
    ("step", lambda cfg: "study 1: Table 3 steps", "fig16_step.png"),
    ("sine", lambda cfg: "study 2: 25 Hz sine", "fig18_sine.png"),
    ("payload", lambda cfg: "study 3: payloads", "fig20_payload.png"),
    ("optimisers", lambda cfg: f"study 4: {len(cfg.algorithms)} optimisers x {cfg.seeds} seeds x {cfg.budget} "
                               f"evaluations, {cfg.workers} worker(s)", "fig15_convergence.png"),
    ("current_limit", lambda cfg: "study 5: current-limit sensitivity", "current_limit.png"),
)

#: the studies that return (result, traces); study 4 takes the progress hook and the runs list
_STUDY: dict[str, Callable[[ReproduceConfig], tuple[dict[str, Any], Any]]] = {
    "step": study_step, "sine": study_sine, "payload": study_payload,
    "current_limit": lambda cfg: (study_current_limit(cfg), {}),
}

#: each study's figure from (its result, its traces, the file, the configuration)
_PLOT: dict[str, Callable[[Mapping[str, Any], Any, Path, ReproduceConfig], None]] = {
    "step": lambda st, tr, path, cfg: plot_steps(tr, path, cfg.step_amplitude_m),
    "sine": lambda st, tr, path, cfg: plot_sines(tr, path, cfg.sine_amplitude_m),
    "payload": lambda st, tr, path, cfg: plot_payloads(tr, path, cfg.step_amplitude_m, st["rig"]),
    "optimisers": lambda st, tr, path, cfg: plot_convergence(st, path),
    "current_limit": lambda st, tr, path, cfg: plot_current_limit(st, path),
}


def _trace_files(key: str, traces: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """(file name under traces/, trace) of a study: ``step-<rig>-<gain set>.csv``,
    ``sine-...``, ``payload-<N>kg.csv``; none for studies 4 and 5."""
    if key == "payload":
        return [(f"payload-{label.replace(' ', '')}.csv", tr) for label, tr in traces.items()]
    return [(f"{key}-{rig}-{gs}.csv", tr) for rig, d in traces.items() for gs, tr in d.items()]


# ---- the whole run ---------------------------------------------------------------------------------------


def config_record(cfg: ReproduceConfig) -> dict[str, Any]:
    """The configuration as the run folder records it: the budget beside it, a plug-in's class by its
    name, a Dask client by what it is (the address when given as one)."""
    d = {f.name: getattr(cfg, f.name) for f in fields(cfg)}
    d["budget"] = cfg.budget
    d["algorithms"] = [algorithm_label(a) for a in cfg.algorithms]
    if cfg.dask is not None and not isinstance(cfg.dask, str):
        d["dask"] = "a distributed.Client"
    return d


def reproduce(cfg: ReproduceConfig, out: Path, *, record: Mapping[str, Any] | None = None,
              progress: Callable[[int, int, str], None] | None = None,
              log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the studies, write the report folder ``out``, return the results."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "traces").mkdir(exist_ok=True)
    studies: dict[str, Any] = {}
    opt_runs: list[dict[str, Any]] = []
    cfg_d = config_record(cfg)
    write_json(out / "run.json", dict(record or {}) | {"config": cfg_d, "state": "running"})
    try:
        return _reproduce(cfg, out, studies, opt_runs, record=record, progress=progress, log=log)
    except KeyboardInterrupt as e:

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

    signum = int(getattr(e, "signum", signal.SIGINT))
    name = signal.Signals(signum).name
    done = [k for k in ("step", "sine", "payload", "optimisers", "current_limit") if k in studies]
    intr = {"signal": name, "exit_status": 128 + signum, "reason": f"interrupted by {name}",
            "at_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"), "studies_finished": done,
            "optimiser_runs_finished": len(opt_runs), "run_dir": str(out)}
    write_json(out / "run.json", dict(record or {}) | {"config": cfg_d, "state": "interrupted", "interrupted": intr})
    slim = {k: ({kk: vv for kk, vv in v.items() if kk != "runs"} if k == "optimisers" else v)
            for k, v in studies.items()}
    write_json(out / "optimiser_runs.json", opt_runs)
    res = {"kind": "reproduce", "state": "interrupted", "interrupted": intr, "config": cfg_d, "studies": slim,
           "out": str(out), "run_dir": str(out), "files": ["run.json", "results.json", "optimiser_runs.json"]}
    write_json(out / "results.json", res)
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
    traces: Mapping[str, Any] = {}

    for key, title, figure in STUDIES:
        t0 = time.perf_counter()
        say(title(cfg))
        if key == "optimisers":
            studies[key] = study_optimisers(cfg, progress, opt_runs)
        else:
            studies[key], traces = _STUDY[key](cfg)
        _PLOT[key](studies[key], traces, out / figure, cfg)
        figures[key] = figure
        for name, tr in _trace_files(key, traces):
            tr.to_csv(out / "traces" / name)
        timing[key] = time.perf_counter() - t0
        traces = {}

    claims = [c for k in ("step", "sine", "payload", "optimisers") for c in studies[k]["claims"]]
    timing["total"] = time.perf_counter() - t_all
    cfg_d = config_record(cfg)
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
    files += write_csvs(out, res)
    res["files"] = files
    # the per-run histories go to their own file; results.json keeps the rest
    opt_runs = studies["optimisers"]["runs"]
    write_json(out / "optimiser_runs.json", opt_runs)
    slim = dict(res)
    slim["studies"] = dict(studies)
    slim["studies"]["optimisers"] = {k: v for k, v in studies["optimisers"].items() if k != "runs"}
    slim["studies"]["optimisers"]["runs_file"] = "optimiser_runs.json"
    write_json(out / "run.json", dict(record or {}) | {"config": cfg_d, "state": "complete"})
    (out / "report.md").write_text(render_report(res))
    write_json(out / "results.json", slim)
    return slim



def stderr_progress() -> Callable[[int, int, str], None] | None:
    if not sys.stderr.isatty():
        return None

    def p(i: int, n: int, what: str) -> None:
        sys.stderr.write(f"\r  optimiser runs {i}/{n} ({what})   ")
        if i == n:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return p
