"""JSON out of the host: one cleaner for every file and every ``--json`` object.

JSON has no NaN or infinity, and numpy's scalars and arrays are not JSON types:
:func:`finite_json` turns NaN into null and +-inf into ``"inf"``/``"-inf"``, numpy scalars
into Python numbers and gain sets into their dicts; :func:`json_default` is the
``default=`` hook of ``json.dumps`` for what is left (numpy scalars and arrays)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from feedrig.optim.space import Gains

__all__ = ["finite_json", "json_default", "write_json", "write_json_compact"]


def finite_json(o: Any) -> Any:
    """JSON has no NaN or infinity: NaN -> null, +-inf -> "inf"/"-inf"; numpy scalars -> Python."""
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float):
        if math.isnan(o):
            return None
        if math.isinf(o):
            return "inf" if o > 0 else "-inf"
        return o
    if isinstance(o, Mapping):
        return {str(k): finite_json(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [finite_json(v) for v in o]
    if isinstance(o, Gains):
        return o.as_dict()
    return o


def json_default(o: Any) -> Any:
    """``json.dumps(default=...)``: numpy scalars and arrays; anything else is a TypeError."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(path: Path, obj: Any) -> None:
    """``obj`` cleaned, indented by 2, one newline at the end (``str()`` of anything else)."""
    path.write_text(json.dumps(finite_json(obj), indent=2, default=str) + "\n")


def write_json_compact(path: Path, obj: Any) -> None:
    """``write_json`` without indentation, for the large files (history.json: one record per
    evaluation): json's C encoder, which an indent turns off (the pure-Python one took as long
    as the paper-scale search itself)."""
    path.write_text(json.dumps(finite_json(obj), separators=(",", ":"), default=str) + "\n")
