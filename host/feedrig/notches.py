"""Notch placement for the commissioning objective: the current-setpoint notches' response (as
the firmware designs them), where a resonance gets one, and their drive parameters. Below
:mod:`feedrig.commissioning`, which places them on a rig's measured plant (``auto_notches``)."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from feedrig import _native  # type: ignore[attr-defined]
from feedrig import frf

__all__ = ["CASCADE_RATIO", "NOTCH_MIN_HEIGHT_DB", "NOTCH_MAX_DEPTH_DB", "filters_response", "place_notches",
           "filter_params"]

#: the cascade rule the placement uses: a speed loop's bandwidth stays below 1/5 of the current
#: loop's (each inner loop 5-10 times faster than the loop around it), so a resonance below that
#: is inside the speed loop's band (the loop handles it, a notch there would take its phase) and
#: one above it is what a notch on the current setpoint is for
CASCADE_RATIO = 5.0
#: a resonance is notched when it stands at least this far above the rigid-body line [dB]
NOTCH_MIN_HEIGHT_DB = 6.0
#: deepest notch placed [dB]
NOTCH_MAX_DEPTH_DB = 40.0


def filters_response(filters: Sequence[Mapping[str, Any]], f_hz: np.ndarray, dt_s: float) -> np.ndarray:
    """The product of the notches' responses at f_hz, each designed as the firmware designs it
    (``_native.biquad_coefficients``, docs/filters.md) at the loop period ``dt_s``."""
    z1 = np.exp(-2j * np.pi * np.asarray(f_hz, dtype=np.float64) * dt_s)
    h = np.ones(len(z1), dtype=np.complex128)
    for flt in filters:
        if flt.get("kind") != "notch":
            continue
        b, a = _native.biquad_coefficients(2, flt["frequency_hz"], 0.7071, flt["width_hz"], flt["depth_db"], dt_s)
        h = h * (b[0] + b[1] * z1 + b[2] * z1 * z1) / (a[0] + a[1] * z1 + a[2] * z1 * z1)
    return h


def place_notches(f_hz: np.ndarray, x_per_icmd: np.ndarray, i_per_icmd: np.ndarray | None, *,
                  above_hz: float, max_notches: int = 2, nyquist_hz: float) -> list[dict[str, Any]]:
    """Notches on the current setpoint from the resonances of a plant response (model or measured):
    the accelerance (j 2 pi f)^2 x / i (x / i_cmd when the current response is not known) is flat
    on the rigid-body line, and a lightly damped mode stands out of it. Every resonance of at least
    3 dB prominence that lies above ``above_hz`` (the highest speed-loop bandwidth the cascade
    allows) and stands at least NOTCH_MIN_HEIGHT_DB over the rigid-body line (the median of the
    accelerance in dB) gets a notch, the highest first, at most ``max_notches``: centre at the
    peak, width 1.5 times the band where the peak stands more than half its height over the line,
    at least 4 zeta f0 (twice the half-power width: room for the mode to move with the payload), depth the peak's height over the line (at most
    NOTCH_MAX_DEPTH_DB). Each says where it went and why."""
    f = np.asarray(f_hz, dtype=np.float64)
    acc = np.asarray(x_per_icmd) * (2j * np.pi * f) ** 2
    if i_per_icmd is not None:
        acc = acc / np.asarray(i_per_icmd)
    mag = 20.0 * np.log10(np.abs(acc))
    line = float(np.median(mag))
    feats = frf.resonances(f, acc, 3.0)
    out = []
    for r in sorted(feats["resonances"], key=lambda r: -r["magnitude_db"]):
        f0, height, zeta = r["frequency_hz"], r["magnitude_db"] - line, r["damping_ratio"]
        why = (f"resonance at {f0:.5g} Hz (zeta {zeta:.3g}) {height:.3g} dB over the rigid-body line"
               if zeta is not None else f"resonance at {f0:.5g} Hz {height:.3g} dB over the rigid-body line")
        if f0 <= above_hz:
            continue  # inside the speed loop's reach: the loop handles it
        if height < NOTCH_MIN_HEIGHT_DB or f0 >= 0.9 * nyquist_hz:
            continue
        z = zeta if zeta is not None and zeta > 0 else 0.02
        # the band where the peak stands more than half its height over the line (a tall, lightly
        # damped mode lifts the loop well beyond its half-power width), and at least twice the
        # half-power width; within the firmware's band (f -+ width/2 inside (0, 0.45 fs))
        k = int(np.argmin(np.abs(f - f0)))
        lo, hi = k, k
        while lo > 0 and mag[lo - 1] > line + height / 2.0:
            lo -= 1
        while hi < len(f) - 1 and mag[hi + 1] > line + height / 2.0:
            hi += 1
        width = max(4.0 * z * f0, 1.5 * float(f[hi] - f[lo]))
        width = min(width, 1.8 * f0, 2.0 * (0.45 * 2.0 * nyquist_hz - f0) * 0.99)
        depth = float(min(height, NOTCH_MAX_DEPTH_DB))
        out.append({"kind": "notch", "frequency_hz": float(f0), "width_hz": float(width), "depth_db": depth,
                    "reason": why + f"; above {above_hz:.4g} Hz, where the speed loop cannot reach (the current "
                                    f"loop's crossover / {CASCADE_RATIO:g}): a notch {depth:.3g} dB deep, "
                                    f"{width:.4g} Hz wide"})
        if len(out) >= max_notches:
            break
    skipped = [r for r in feats["resonances"] if r["frequency_hz"] <= above_hz]
    for r in skipped:
        out.append({"kind": "none", "frequency_hz": float(r["frequency_hz"]),
                    "reason": f"resonance at {r['frequency_hz']:.5g} Hz left alone: below {above_hz:.4g} Hz, inside "
                              "the speed loop's reach (a notch there would take the loop's phase)"})
    return out


#: the firmware's current-setpoint biquads (docs/filters.md), in the order they run
SETPOINT_FILTERS: tuple[str, ...] = ("i_filt1", "i_filt2")


def filter_params(filters: Sequence[Mapping[str, Any]], table: Mapping[str, Any] | None = None) -> dict[str, float]:
    """The drive parameters that put the placed notches into the firmware's current-setpoint
    biquads, by name (``i_filt1_*``, ``i_filt2_*``, docs/filters.md); ValueError when ``table``
    (the firmware's parameter table by name) has none, or more notches than biquads are asked."""
    notches = [x for x in filters if x.get("kind") == "notch"]
    slots = [n for n in SETPOINT_FILTERS if table is None or f"{n}_type" in table]
    if notches and not slots:
        raise ValueError("the drive has no current-setpoint biquads (a firmware without issue 17's filters): "
                         "notches cannot be placed")
    if len(notches) > len(slots):
        raise ValueError(f"{len(notches)} notches asked, the drive has {len(slots)} current-setpoint biquads")
    out: dict[str, float] = {}
    for slot, n in zip(slots, notches):
        out.update({f"{slot}_type": 2.0, f"{slot}_f_hz": float(n["frequency_hz"]),
                    f"{slot}_width_hz": float(n["width_hz"]), f"{slot}_depth_db": float(n["depth_db"])})
    return out
