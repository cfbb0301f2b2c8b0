"""What the report may say about a rig, taken from the rig itself (never from the shipped paper
rigs): its limits, moving mass, modes and the rig file's keys."""

from __future__ import annotations

import math
import os
import tomllib
from typing import Any, Mapping

from feedrig import _native  # type: ignore[attr-defined]
from feedrig.rig import resolve_rig

__all__ = ["X_PARTICIPATION", "rig_facts", "minimum_current_a"]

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


def minimum_current_a(distance_m: float, time_s: float, mass_kg: float, kf_n_a: float) -> float:
    """The smallest peak current that moves ``mass_kg`` by ``distance_m`` from
    rest to rest in ``time_s`` (bang-bang: a = 4 d / t^2)."""
    return 4.0 * distance_m / time_s ** 2 * mass_kg / kf_n_a
