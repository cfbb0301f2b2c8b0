"""What a tuning run leaves behind: the history as CSV and JSON, the best gains
as JSON, as a C header for the firmware (``fr_gains_t``) and as a CANopen DCF
fragment, and the figures (fitness per generation as the paper's Fig. 15, the
step response before and after as Fig. 16, the response at each payload)."""

from __future__ import annotations

import csv
import os
from datetime import datetime
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from feedrig import resources
from feedrig.jsonout import finite_json, write_json, write_json_compact
from feedrig.optim import GenerationRecord, Gains, TuneResult
from feedrig.optim.space import GENE_NAMES

__all__ = [
    "default_run_dir",
    "finite_json",
    "write_json",
    "write_json_compact",
    "history_rows",
    "write_history_csv",
    "write_generations_csv",
    "history_json",
    "c_header",
    "dcf_fragment",
    "dcf_full",
    "DRIVE_EDS_PATH",
    "DCF_OBJECTS",
    "DCF_DATATYPE",
    "plot_fitness_history",
    "plot_step_traces",
    "plot_compare",
]

#: CANopen objects of the gains (CiA 402 control parameter sets):
#: gene -> (index, sub-index, parameter name, unit)
DCF_OBJECTS: dict[str, tuple[int, int, str, str]] = {
    "ki": (0x60F6, 1, "Current control parameter set: gain K_i", "1/A"),
    "ti_s": (0x60F6, 2, "Current control parameter set: integration time T_i", "s"),
    "kv": (0x60F9, 1, "Velocity control parameter set: gain K_v", "A/(m/s)"),
    "tv_s": (0x60F9, 2, "Velocity control parameter set: integration time T_v", "s"),
    "kp": (0x60FB, 1, "Position control parameter set: gain K_p", "1/s"),
}

#: the drive's EDS (generated from its object dictionary), the base of the full DCF
DRIVE_EDS_PATH = resources.eds_path()

#: the bit rates CiA 306 names in [DeviceComissioning] Baudrate [kbit/s]
DCF_BAUD_KBIT = (10, 20, 50, 125, 250, 500, 800, 1000)

GENE_UNITS: dict[str, str] = {"ki": "1/A", "ti_s": "s", "kv": "A/(m/s)", "tv_s": "s", "kp": "1/s"}


def unused_path(base: Path) -> Path:
    """``base``, or ``base-2``, ``base-3``... the first that does not exist yet."""
    p, i = base, 2
    while p.exists():
        p = base.with_name(f"{base.name}-{i}")
        i += 1
    return p


def default_run_dir(kind: str, seed: int, root: str | os.PathLike[str] = "runs") -> Path:
    """``runs/<YYYYmmdd-HHMMSS>-<kind>-s<seed>`` (``-2``, ``-3``... if taken)."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return unused_path(Path(root) / f"{stamp}-{kind}-s{seed}")


# ---- history ----------------------------------------------------------------------------------


def _load_key(payload_kg: float, n_loads: int, name: str) -> str:
    return name if n_loads == 1 else f"{name}@{payload_kg:g}kg"


_PER_LOAD = ("fitness", "reason", "iae", "iso", "settling_time_s", "settled", "overshoot_pct", "rise_time_s",
             "steady_state_error_m", "peak_current_a", "fault_time_s",
             # the rest of step_metrics (feedrig.rigset.HISTORY_METRICS): the paper's fitness of the trial
             # beside the objective's, and what a user objective may read
             "step_fitness", "itae", "settling_time_5pct_s", "settled_5pct", "rise_reached", "finite", "faulted",
             "step_start_s", "amplitude_m", "test_length_s")


def history_rows(result: TuneResult, payloads_kg: Sequence[float]) -> tuple[list[str], list[dict[str, Any]]]:
    """(columns, rows): one row per evaluated gain set, per-payload metrics
    flattened (``iae`` for one payload, ``iae@10kg`` for several)."""
    n = len(payloads_kg)
    from feedrig.optim.space import FF_GENE_NAMES

    ff = [n for n in FF_GENE_NAMES if result.records and n in result.records[0].gains.as_dict()]
    cols = ["index", "generation", *GENE_NAMES, *ff, "fitness", "reason"]
    if n > 1:
        cols += [_load_key(p, n, k) for p in payloads_kg for k in _PER_LOAD]
    else:
        cols += [k for k in _PER_LOAD if k not in ("fitness", "reason")]
    rows: list[dict[str, Any]] = []
    for r in result.records:
        row: dict[str, Any] = {"index": r.index, "generation": r.generation, **r.gains.as_dict(),
                               "fitness": r.fitness, "reason": r.reason}
        for lr in r.metrics.get("loads", []):
            p = float(lr["payload_kg"])
            for k in _PER_LOAD:
                if n == 1 and k in ("fitness", "reason"):
                    continue
                if k in lr:
                    row[_load_key(p, n, k)] = lr[k]
        rows.append(row)
    return cols, rows


def write_history_csv(path: Path, result: TuneResult, payloads_kg: Sequence[float]) -> None:
    cols, rows = history_rows(result, payloads_kg)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for row in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})


def generation_dicts(history: Sequence[GenerationRecord]) -> list[dict[str, Any]]:
    return [{"generation": h.generation, "best_fitness": h.best_fitness, "mean_fitness": h.mean_fitness,
             "population_best": h.population_best, "evaluations": h.evaluations} for h in history]


def write_generations_csv(path: Path, history: Sequence[GenerationRecord]) -> None:
    rows = generation_dicts(history)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["generation", "best_fitness", "mean_fitness", "population_best",
                                          "evaluations"])
        w.writeheader()
        for row in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})


def history_json(result: TuneResult) -> dict[str, Any]:
    return {
        "optimiser": result.optimiser,
        "stop_reason": result.stop_reason,
        "generations": generation_dicts(result.history),
        "evaluations": [{"index": r.index, "generation": r.generation, "gains": r.gains.as_dict(),
                         "fitness": r.fitness, "reason": r.reason, "metrics": dict(r.metrics)}
                        for r in result.records],
    }


# ---- the best gains for the drive ---------------------------------------------------------------


def _c_double(v: float) -> str:
    s = repr(float(v))
    return s if ("e" in s or "." in s) else s + ".0"


def c_header(gains: Gains, *, comment: str = "", guard: str = "FEEDRIG_TUNED_GAINS_H") -> str:
    """A C header with the gains as ``#define``s and as a ``static const
    fr_gains_t`` initialiser in the field order of fr_params.h (ki, ti_s, kv,
    tv_s, kp); values printed with 17 significant digits (round-trip exact)."""
    lines = ["/* Tuned servo gains, generated by feedrig tune. Do not edit."]
    for ln in comment.splitlines():
        lines.append(f" * {ln}".rstrip())
    lines += [" */", f"#ifndef {guard}", f"#define {guard}", "", '#include "feedrig/fr_params.h"', ""]
    for n in GENE_NAMES:
        lines.append(f"#define FR_TUNED_{n.upper():<5} {_c_double(getattr(gains, n)):<24} /* [{GENE_UNITS[n]}] */")
    lines += ["", "/* fr_gains_t field order: ki, ti_s, kv, tv_s, kp */",
              "static const fr_gains_t fr_tuned_gains = {",
              "    " + ", ".join(f"FR_TUNED_{n.upper()}" for n in GENE_NAMES), "};", "",
              f"#endif /* {guard} */", ""]
    return "\n".join(lines)


#: CANopen data type of the gain objects, as feedrig-drive.eds declares them: REAL64.
DCF_DATATYPE = 0x0011


def dcf_fragment(gains: Gains, *, comment: str = "") -> str:
    """A CANopen DCF fragment (INI) with the gains in the CiA 402 control
    parameter objects: 0x60F6 sub 1/2 (current loop gain / integration time),
    0x60F9 sub 1/2 (velocity loop), 0x60FB sub 1 (position loop gain).
    DataType 0x0011 (REAL64), as the drive's EDS declares these objects, in
    the firmware's SI units (1/A, s, A/(m/s), s, 1/s); the values are the
    gains' doubles printed with ``repr`` (shortest round-trip exact form)."""
    lines = ["; Tuned servo gains, generated by feedrig tune (DCF fragment: merge into the drive's DCF)."]
    for ln in comment.splitlines():
        lines.append(f"; {ln}".rstrip())
    lines.append(f"; DataType 0x{DCF_DATATYPE:04X} = REAL64, SI units: K_i [1/A], T_i [s], K_v [A/(m/s)], T_v [s], "
                 "K_p [1/s]")
    for n in GENE_NAMES:
        idx, sub, name, unit = DCF_OBJECTS[n]
        lines += ["", f"[{idx:04X}sub{sub}]", f"ParameterName={name} [{unit}]", "ObjectType=0x7",
                  f"DataType=0x{DCF_DATATYPE:04X}", "AccessType=rw", f"ParameterValue={float(getattr(gains, n))!r}"]
    return "\n".join(lines) + "\n"


def dcf_full(gains: Gains, *, node_id: int = 1, baud_kbit: int = 1000, node_name: str = "feedrig drive",
             comment: str = "", eds_path: Path | None = None) -> str:
    """A complete CANopen DCF (CiA 306): the drive's EDS as it is, the tuned gains as
    ``ParameterValue`` of 0x60F6 sub 1/2, 0x60F9 sub 1/2 and 0x60FB sub 1 (REAL64, SI units,
    the doubles printed with ``repr``: exact), and ``[DeviceComissioning]`` with the node id and
    bit rate. ``canopen.import_od`` loads it; ``RemoteNode.load_configuration`` writes the gains.
    A node id outside 1..127 or a bit rate CiA 306 does not name is refused (ValueError)."""
    if not (isinstance(node_id, int) and 1 <= node_id <= 127):
        raise ValueError(f"node_id: a CANopen node id 1..127, got {node_id!r}")
    if baud_kbit not in DCF_BAUD_KBIT:
        raise ValueError(f"baud_kbit: one of {', '.join(map(str, DCF_BAUD_KBIT))} kbit/s, got {baud_kbit!r}")
    values = {f"{idx:04X}sub{sub}": float(getattr(gains, gene)) for gene, (idx, sub, _n, _u) in DCF_OBJECTS.items()}
    eds = (eds_path or DRIVE_EDS_PATH).read_text()
    out: list[str] = ["; Device configuration file (CiA 306) of the feedrig drive, written by feedrig tune:",
                      "; the drive's EDS with the tuned gains as ParameterValue (REAL64, SI units: K_i [1/A],",
                      "; T_i [s], K_v [A/(m/s)], T_v [s], K_p [1/s]) and the node id / bit rate below."]
    out += [f"; {ln}".rstrip() for ln in comment.splitlines()]
    section = ""
    seen: set[str] = set()
    for line in eds.splitlines():
        st = line.strip()
        if st.startswith("[") and st.endswith("]"):
            if section in values and section not in seen:
                raise ValueError(f"the EDS section [{section}] has no DefaultValue to follow")  # pragma: no cover
            section = st[1:-1]
        out.append(line)
        if section in values and st.startswith("DefaultValue="):
            out.append(f"ParameterValue={values[section]!r}")
            seen.add(section)
        if section == "FileInfo" and st.startswith("FileName="):
            out[-1] = "FileName=best_gains.dcf"
    missing = sorted(set(values) - seen)
    if missing:
        raise ValueError(f"the drive's EDS lacks the gain objects {', '.join(missing)}")
    out += ["", "[DeviceComissioning]", f"NodeID=0x{node_id:02X}", f"NodeName={node_name}", f"Baudrate={baud_kbit}",
            "NetNumber=0", "NetworkName=feedrig", "CANopenManager=0", "LSS_SerialNumber=0", ""]
    return "\n".join(out) + "\n"


# ---- figures ------------------------------------------------------------------------------------


def plot_fitness_history(history: Sequence[GenerationRecord], path: Path, *, title: str = "") -> None:
    """Best (so far) and mean fitness per generation, as the paper's Fig. 15."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = [h.generation for h in history]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(g, [h.best_fitness for h in history], lw=1.6, label="best fitness")
    ax.plot(g, [h.mean_fitness for h in history], lw=1.2, label="mean fitness")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness F (Eq. 5)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_step_traces(traces: Mapping[str, Any], path: Path, *, title: str = "") -> bool:
    """``{label: Trace or None}`` overlaid with the reference (None: left out,
    a faulted run without a readable capture); False when none is left."""
    from feedrig.plots import plot_responses

    have = {k: v for k, v in traces.items() if v is not None}
    if not have:
        return False
    left = [k for k, v in traces.items() if v is None]
    t = title + (f" (no trace: {', '.join(left)})" if left else "")
    plot_responses(have, path, title=t)
    return True


def plot_compare(best: Mapping[str, Sequence[float]], curves: Mapping[str, Sequence[Sequence[tuple[int, float]]]],
                 path: Path, *, reach: float | None = None, title: str = "") -> None:
    """Left: the best fitness of every run per algorithm (box plot and points);
    right: the median best-so-far fitness against the evaluations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(best)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    a1.boxplot([list(best[n]) for n in names], tick_labels=names)
    for i, n in enumerate(names):
        a1.plot(np.full(len(best[n]), i + 1.0), list(best[n]), "k.", alpha=0.5)
    if reach is not None:
        a1.axhline(reach, color="r", ls="--", lw=1.0, label=f"reach {reach:.4g}")
        a1.legend(loc="best", fontsize=8)
    a1.set_ylabel("best fitness")
    a1.grid(True, alpha=0.3)
    for n in names:
        runs = [c for c in curves.get(n, []) if c]
        if not runs:
            continue
        grid = np.unique(np.concatenate([[e for e, _ in c] for c in runs]))
        ys = []
        for c in runs:
            e = np.array([x for x, _ in c], dtype=float)
            f = np.array([y for _, y in c], dtype=float)
            idx = np.searchsorted(e, grid, side="right") - 1
            ys.append(np.where(idx >= 0, f[np.clip(idx, 0, None)], np.nan))
        a2.plot(grid, np.nanmedian(np.vstack(ys), axis=0), lw=1.4, label=n)
    a2.set_xlabel("evaluations")
    a2.set_ylabel("median best-so-far fitness")
    a2.grid(True, alpha=0.3)
    a2.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
