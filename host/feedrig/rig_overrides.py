"""Rig-file keys changed without editing the file (issue 24).

An override names a key by its dotted path in the rig file's tables (``mechanics.mass_kg``,
``friction.coulomb_n``, ``mechanics.payload.inertia_kg_m2``) and gives a TOML value
(``14.9``, ``inf``, ``true``, ``"rigid"``, ``[0.1, 0.2]``). :func:`derived_rig` writes the
base file with the overrides applied to a content-addressed file under the user's temporary
folder and returns its path; the plant loads and checks it as it does any rig file, so a key
or value it refuses is named by its loader. ``open_rig(rig, overrides={...})`` and
``--set KEY=VALUE`` on every command use it.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["OverrideError", "apply_overrides", "derived_rig", "get_key", "parse_set", "rig_document"]

Value = Any


class OverrideError(ValueError):
    """An override that cannot apply; the message names the key (and the file)."""


def parse_set(text: str, option: str = "--set") -> tuple[str, Value]:
    """``KEY=VALUE`` -> (key, value), the value read as TOML (a bare word that is not TOML is
    refused rather than guessed: quote strings, ``model="rigid"``)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise OverrideError(f"{option}: expected KEY=VALUE with KEY a dotted rig-file key, e.g. mechanics.mass_kg=20 "
                            f"(got {text!r})")
    parts = key.split(".")
    if any(not p or not all(c.isalnum() or c == "_" for c in p) for p in parts):
        raise OverrideError(f"{option}: {key!r}: a key is dotted names of letters, digits and '_'")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        raise OverrideError(f"{option}: {key}: {raw.strip()!r} is not a TOML value (a number, true/false, a "
                            "quoted string or an array)") from None
    return key, value


def rig_document(path: str | os.PathLike[str]) -> dict[str, Any]:
    p = Path(path)
    try:
        with open(p, "rb") as f:
            return tomllib.load(f)
    except OSError as e:
        raise OverrideError(f"rig: {p}: cannot read ({e.strerror or e})") from None
    except tomllib.TOMLDecodeError as e:
        raise OverrideError(f"rig: {p}: not valid TOML ({e})") from None


def get_key(doc: Mapping[str, Any], key: str) -> Value:
    """The value at a dotted key (KeyError naming it when absent)."""
    cur: Any = doc
    for i, part in enumerate(key.split(".")):
        if not isinstance(cur, Mapping) or part not in cur:
            raise KeyError(f"{key}: no {'.'.join(key.split('.')[:i + 1])} in the rig file")
        cur = cur[part]
    return cur


def apply_overrides(doc: Mapping[str, Any], overrides: Mapping[str, Value], source: str = "rig") -> dict[str, Any]:
    """A copy of ``doc`` with each dotted key set. A key may be new in an existing table (the
    loader then checks it is one it knows); its tables must exist, and a table cannot be replaced
    by a value nor a value by a table."""
    out = _copy(doc)
    for key, value in overrides.items():
        parts = key.split(".")
        cur: dict[str, Any] = out
        for i, part in enumerate(parts[:-1]):
            nxt = cur.get(part)
            if not isinstance(nxt, dict):
                where = ".".join(parts[:i + 1])
                raise OverrideError(f"{source}: {key}: there is no table [{where}] in the rig file"
                                    if nxt is None else f"{source}: {key}: {where} is a value, not a table")
            cur = nxt
        leaf = parts[-1]
        if isinstance(cur.get(leaf), dict):
            raise OverrideError(f"{source}: {key}: is a table; set its keys ({key}.NAME=VALUE)")
        if isinstance(value, dict):
            raise OverrideError(f"{source}: {key}: a value, not a table, is expected")
        if isinstance(value, float) and math.isnan(value):
            raise OverrideError(f"{source}: {key}: nan is not a value a rig key takes")
        cur[leaf] = value
    return out


def _copy(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _copy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_copy(x) for x in v]
    return v


def _cache_dir() -> Path:
    d = Path(tempfile.gettempdir()) / f"feedrig-{os.getuid()}" / "rigs"
    d.mkdir(parents=True, exist_ok=True)
    return d


def derived_rig(path: str | os.PathLike[str], overrides: Mapping[str, Value]) -> Path:
    """The rig file at ``path`` with ``overrides`` applied, written once per content (the name
    carries the base file's stem and a hash of the result) and returned. The description says
    which keys were changed from which file."""
    import tomli_w

    base = Path(path).resolve()
    if not overrides:
        return base
    doc = apply_overrides(rig_document(base), overrides, source=str(base))
    listed = ", ".join(f"{k}={tomli_w.dumps({'v': v}).strip()[4:]}" for k, v in overrides.items())
    doc["description"] = f"{doc.get('description', '')} [overrides of {base.name}: {listed}]".strip()
    text = tomli_w.dumps(doc)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    out = _cache_dir() / f"{base.stem}-{digest}.toml"
    if not out.is_file() or out.read_text() != text:
        tmp = out.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, out)
    return out
