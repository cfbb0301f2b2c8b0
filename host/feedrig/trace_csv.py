"""Reading a recorded or measured trace from CSV (issue 24).

Two layouts are read, told apart by the header row:

* the project's own, as ``Trace.to_csv`` / ``feedrig step --trace-out`` write it: a header
  of channel names with their units (``t_s,ref_m,encoder_m,...``), one row per sample,
  numbers printed with 17 significant digits so the values come back bit for bit;
* a generic measured one (docs/research.md): ``time_s``, ``reference_m``, ``position_m``
  and optionally ``current_a`` (any column order, other columns kept as they are). They
  are mapped onto the channels the metrics read: ``ref_m``, ``encoder_m``, ``i_meas_a``.

Time must increase on a uniform grid (within 1e-6 of the mean period, relative: a logger's
rounding, not a missing sample); every value must be a finite number. Errors name the file,
the row and the column. Nothing here knows the rig: :meth:`feedrig.rig.Trace.from_csv`
builds the Trace from what :func:`read_trace_csv` returns.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["GENERIC_COLUMNS", "TraceCsv", "TraceCsvError", "read_trace_csv"]

FloatArray = NDArray[np.float64]

#: the generic layout's column names and the channel each maps onto (None: the time)
GENERIC_COLUMNS: dict[str, str | None] = {
    "time_s": None, "reference_m": "ref_m", "position_m": "encoder_m", "current_a": "i_meas_a",
}
_REQUIRED_OWN = ("t_s", "ref_m", "encoder_m")
_REQUIRED_GENERIC = ("time_s", "reference_m", "position_m")
_UNIFORM_RTOL = 1e-6


class TraceCsvError(ValueError):
    """A trace CSV that cannot be read as a trace; the message names the file and the place."""


@dataclass
class TraceCsv:
    """What a trace CSV holds: the time of each sample and the channels, in file order."""

    path: Path
    layout: str  # "feedrig" or "generic"
    t_s: FloatArray
    channels: dict[str, FloatArray] = field(default_factory=dict)

    @property
    def sample_period_s(self) -> float:
        return float((self.t_s[-1] - self.t_s[0]) / (len(self.t_s) - 1))


def read_trace_csv(path: str | os.PathLike[str]) -> TraceCsv:
    """Read ``path`` (either layout); raise :class:`TraceCsvError` naming what is wrong."""
    p = Path(path)
    try:
        with open(p, newline="") as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise TraceCsvError(f"{p}: cannot read the trace ({e.strerror or e})") from None
    except UnicodeDecodeError:
        raise TraceCsvError(f"{p}: not a text CSV file") from None
    rows = [r for r in rows if r and not (len(r) == 1 and not r[0].strip())]
    if not rows:
        raise TraceCsvError(f"{p}: empty: expected a header row and samples")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise TraceCsvError(f"{p}: header: column {', '.join(dup)} given twice")
    if "t_s" in header:
        layout, required = "feedrig", _REQUIRED_OWN
    elif "time_s" in header:
        layout, required = "generic", _REQUIRED_GENERIC
    else:
        raise TraceCsvError(f"{p}: header: no time column: expected the project's layout (t_s, ref_m, "
                            f"encoder_m, ...) or the generic one (time_s, reference_m, position_m[, current_a]); "
                            f"got {', '.join(header)}")
    missing = [c for c in required if c not in header]
    if missing:
        raise TraceCsvError(f"{p}: header: missing column {', '.join(missing)} (the {layout} layout needs "
                            f"{', '.join(required)})")
    body = rows[1:]
    if len(body) < 2:
        raise TraceCsvError(f"{p}: {len(body)} sample row(s): a trace needs at least 2")
    data = np.empty((len(body), len(header)), dtype=np.float64)
    for i, r in enumerate(body):
        line = i + 2
        if len(r) != len(header):
            raise TraceCsvError(f"{p}: row {line}: {len(r)} values for {len(header)} columns")
        for j, cell in enumerate(r):
            try:
                v = float(cell)
            except ValueError:
                raise TraceCsvError(f"{p}: row {line}, column {header[j]}: not a number ({cell.strip()!r})") from None
            if not math.isfinite(v):
                raise TraceCsvError(f"{p}: row {line}, column {header[j]}: must be finite (got {cell.strip()})")
            data[i, j] = v
    time_col = "t_s" if layout == "feedrig" else "time_s"
    t = data[:, header.index(time_col)].copy()
    dt = np.diff(t)
    if np.any(dt <= 0.0):
        k = int(np.argmax(dt <= 0.0))
        raise TraceCsvError(f"{p}: row {k + 3}, column {time_col}: time must increase ({t[k]!r} then {t[k + 1]!r})")
    period = (t[-1] - t[0]) / (len(t) - 1)
    worst = int(np.argmax(np.abs(dt - period)))
    if abs(dt[worst] - period) > _UNIFORM_RTOL * period:
        raise TraceCsvError(f"{p}: row {worst + 3}, column {time_col}: samples must be on a uniform grid "
                            f"(step {dt[worst]!r} s against a mean period of {period!r} s; resample the "
                            "measurement first)")
    channels: dict[str, FloatArray] = {}
    for j, name in enumerate(header):
        if name == time_col:
            continue
        key = GENERIC_COLUMNS.get(name, name) if layout == "generic" else name
        if key is None:
            continue
        if key in channels:
            raise TraceCsvError(f"{p}: header: column {name} maps onto channel {key}, which another column "
                                "already gives")
        channels[key] = data[:, j].copy()
    return TraceCsv(path=p, layout=layout, t_s=t, channels=channels)
