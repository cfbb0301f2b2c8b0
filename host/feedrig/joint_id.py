"""Joint identification by the half-power method (the paper's Section 2.2.3).

From a receptance magnitude |H(f)| [m/N] of a joint carrying a mass M, measured
(a CSV of a hammer or shaker test) or simulated (the receptance of a rig's modal
model, :func:`rig_receptance`): the resonance f_r, the half-power frequencies
f_1 < f_2, and

    K  = 4 pi^2 f_r^2 M,   xi = (f_2 - f_1) / (2 f_r),   c = 2 xi sqrt(K M) = 4 pi f_r xi M.

The paper prints c = 4 M pi^2 f_r^2 xi, which has units of N/m, not N s/m: a
misprint. The dimensionally correct form above is used, and :data:`FORMULA` says so
wherever a result is reported. The numerics are the plant library's
(``identify_joint_half_power``, ``receptance_m_per_n``; docs/mechanics.md).
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from feedrig.rig import RigFileError, resolve_rig

__all__ = ["JointEstimate", "FORMULA", "identify_joint", "rig_receptance", "read_frf_csv", "write_frf_csv",
           "FRF_COLUMNS", "JOINT_KEYS", "write_joint_rig"]

#: How c is computed, for every report of it.
FORMULA = ("K = 4 pi^2 f_r^2 M, xi = (f_2 - f_1) / (2 f_r), c = 2 xi sqrt(K M) = 4 pi f_r xi M "
           "(the dimensionally correct form; the paper prints c = 4 M pi^2 f_r^2 xi, which is N/m, not N s/m)")

#: ``joint-id --joint NAME``: the rig-file keys (flexible mechanics, per slider) an identified joint
#: is written to: (stiffness [N/m], damping [N s/m])
JOINT_KEYS = {
    "bench-normal": ("mechanics.bench_joint.k_normal_n_m", "mechanics.bench_joint.c_normal_n_s_m"),
    "bench-parallel": ("mechanics.bench_joint.k_parallel_n_m", "mechanics.bench_joint.c_parallel_n_s_m"),
    "guide-z": ("mechanics.guide_joint.k_z_n_m", "mechanics.guide_joint.c_z_n_s_m"),
}

#: The columns of a frequency-response CSV.
FRF_COLUMNS = ("frequency_hz", "magnitude_m_per_n")


@dataclass(frozen=True)
class JointEstimate:
    f_r_hz: float
    f1_hz: float
    f2_hz: float
    peak_m_per_n: float
    stiffness_n_per_m: float
    damping_ratio: float
    damping_n_s_per_m: float
    mass_kg: float

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "formula": FORMULA}


def identify_joint(f_hz: Sequence[float] | NDArray[np.float64], magnitude_m_per_n: Sequence[float] | NDArray[np.float64],
                   mass_kg: float) -> JointEstimate:
    """K, xi and c of the joint from |H(f)|. ValueError naming what is wrong with the data
    (sizes, order, no peak inside the band, a half-power point outside it, mass)."""
    from feedrig import _native

    if not (math.isfinite(mass_kg) and mass_kg > 0.0):
        raise ValueError(f"mass_kg must be finite and > 0 kg (got {mass_kg!r})")
    f = [float(v) for v in f_hz]
    h = [float(v) for v in magnitude_m_per_n]
    d = _native.identify_joint(f, h, float(mass_kg))
    return JointEstimate(f_r_hz=d["f_r_hz"], f1_hz=d["f1_hz"], f2_hz=d["f2_hz"], peak_m_per_n=d["peak"],
                         stiffness_n_per_m=d["stiffness_n_per_m"], damping_ratio=d["damping_ratio"],
                         damping_n_s_per_m=d["damping_n_s_per_m"], mass_kg=float(mass_kg))


def rig_receptance(rig: str | os.PathLike[str], f_hz: Sequence[float] | NDArray[np.float64], *, at: str,
                   force_at: str, relative_to: str | None = None,
                   payload_kg: float | None = None) -> NDArray[np.complex128]:
    """The simulated receptance [m/N] of a rig's mechanics: X displacement at point ``at``
    (minus that at ``relative_to``, which takes out the rigid-body motion of the free axis)
    per harmonic force along X at ``force_at``. Points: motor, encoder, mirror, payload, guide."""
    from feedrig import _native

    path = str(resolve_rig(rig))
    f = [float(v) for v in f_hz]
    try:
        h = np.asarray(_native.rig_receptance(path, payload_kg, at, force_at, f))
        if relative_to is not None:
            h = h - np.asarray(_native.rig_receptance(path, payload_kg, relative_to, force_at, f))
    except _native.RigFileError as e:
        raise RigFileError(str(e)) from None
    return h


def read_frf_csv(path: str | os.PathLike[str]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A frequency response from CSV with the header ``frequency_hz,magnitude_m_per_n``
    (extra columns are ignored). ValueError naming the file, line and column."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"{path}: empty file (expected a header {','.join(FRF_COLUMNS)})")
    header = [c.strip() for c in rows[0]]
    missing = [c for c in FRF_COLUMNS if c not in header]
    if missing:
        raise ValueError(f"{path}: header lacks {', '.join(missing)} (has {', '.join(header)}; "
                         f"expected {','.join(FRF_COLUMNS)})")
    cols = [header.index(c) for c in FRF_COLUMNS]
    f, h = [], []
    for n, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        vals = []
        for name, c in zip(FRF_COLUMNS, cols):
            try:
                v = float(row[c])
            except (IndexError, ValueError):
                raise ValueError(f"{path}: line {n}: {name}: not a number "
                                 f"(got {row[c] if c < len(row) else 'nothing'!r})") from None
            if not math.isfinite(v) or v < 0.0 or (name == "frequency_hz" and v == 0.0):
                raise ValueError(f"{path}: line {n}: {name}: must be finite and "
                                 f"{'> 0' if name == 'frequency_hz' else '>= 0'} (got {v!r})")
            vals.append(v)
        f.append(vals[0])
        h.append(vals[1])
    if len(f) < 3:
        raise ValueError(f"{path}: needs at least 3 samples (has {len(f)})")
    return np.asarray(f, dtype=np.float64), np.asarray(h, dtype=np.float64)


def write_frf_csv(path: str | os.PathLike[str], f_hz: NDArray[np.float64], magnitude_m_per_n: NDArray[np.float64]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(FRF_COLUMNS)
        for f, h in zip(f_hz, magnitude_m_per_n):
            w.writerow([repr(float(f)), repr(float(h))])


def write_joint_rig(base: str | os.PathLike[str], out: str | os.PathLike[str], joint: str,
                    estimate: JointEstimate, payload_kg: float | None = None) -> dict[str, float]:
    """A copy of the rig file ``base`` with the joint ``joint`` (:data:`JOINT_KEYS`) set to the
    identified stiffness and damping, written to ``out`` and loaded and assembled there (a
    RigFileError naming the file and key if the plant refuses it). The file's stiffness is the
    identified K divided by ``mechanics.scale.joint_stiffness`` (the assembly multiplies every
    joint stiffness by it), so the rig's joint is the identified one; the damping is written as
    identified. The values are the rig's per-slider joint, as the paper's Section 2.2.3 reads its
    identification. Returns {key: value written}."""
    import tomli_w

    from feedrig.rig import check_rig
    from feedrig.rig_overrides import OverrideError, apply_overrides, get_key, rig_document

    if joint not in JOINT_KEYS:
        raise ValueError(f"joint: one of {', '.join(JOINT_KEYS)} (got {joint!r})")
    src = resolve_rig(base)
    doc = rig_document(src)
    mech = doc.get("mechanics")
    if not isinstance(mech, dict) or mech.get("model") != "flexible":
        raise ValueError(f"rig: {src}: the joints are keys of the built-in flexible mechanics "
                         f"(mechanics.model = \"flexible\"; this rig's is {mech.get('model') if isinstance(mech, dict) else None!r})")
    try:
        scale = float(get_key(doc, "mechanics.scale.joint_stiffness"))
    except KeyError:
        scale = 1.0
    k_key, c_key = JOINT_KEYS[joint]
    values = {k_key: float(estimate.stiffness_n_per_m) / scale, c_key: float(estimate.damping_n_s_per_m)}
    for key in values:  # a joint table the file leaves to its defaults: add it
        mech.setdefault(key.split(".")[1], {})
    try:
        new = apply_overrides(doc, values, source=str(src))
    except OverrideError as e:
        raise ValueError(str(e)) from None
    new["description"] = (f"{doc.get('description', '')} [joint-id: {joint} from f_r {estimate.f_r_hz:.6g} Hz, "
                          f"xi {estimate.damping_ratio:.6g}, M {estimate.mass_kg:.6g} kg; base {src.name}]").strip()
    dst = Path(out)
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(tomli_w.dumps(new))
    check_rig(dst, payload_kg)
    return values
