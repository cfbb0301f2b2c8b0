"""The servo-gain search space.

``Gains`` is the five-gene individual E = [K_i, T_i, K_v, T_v, K_p] of the paper
(names ki, ti_s, kv, tv_s, kp).  ``GainSpace`` maps gains to and from the
normalised coordinates ``[0, 1]^5`` in which every optimiser works; a gene with
``log=True`` is mapped logarithmically, so "uniform in its range" in normalised
coordinates is log-uniform in physical units for that gene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from feedrig.gains import GENE_NAMES, PAPER_TABLE3, Gains

__all__ = [
    "GENE_NAMES",
    "Gains",
    "GeneRange",
    "GainSpace",
    "PAPER_TABLE3",
    "FF_GENE_NAMES",
    "FFGains",
    "FFGainSpace",
    "gains_from_dict",
]

@dataclass(frozen=True)
class GeneRange:
    """Range ``[low, high]`` of one gene (``0 < low < high``); ``log`` maps it
    logarithmically to the normalised coordinate."""

    low: float
    high: float
    log: bool = False


@dataclass(frozen=True)
class GainSpace:
    """Per-gene ranges.  Defaults: see docs/tuning.md ("Search space")."""

    ki: GeneRange = GeneRange(1.0, 100.0)
    ti_s: GeneRange = GeneRange(1e-4, 2.0, log=True)
    kv: GeneRange = GeneRange(10.0, 1000.0)
    tv_s: GeneRange = GeneRange(1e-4, 2.0, log=True)
    kp: GeneRange = GeneRange(10.0, 1000.0)

    def __post_init__(self) -> None:
        for name in GENE_NAMES:
            g = getattr(self, name)
            if not isinstance(g, GeneRange):
                raise ValueError(f"GainSpace.{name} must be a GeneRange (got {g!r})")
            lo, hi = float(g.low), float(g.high)
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ValueError(f"GainSpace.{name}: low and high must be finite (got {lo}, {hi})")
            if not lo > 0.0:
                raise ValueError(f"GainSpace.{name}: low must be > 0 (got {lo})")
            if not lo < hi:
                raise ValueError(
                    f"GainSpace.{name}: low must be < high (got low={lo}, high={hi})"
                )

    # -- descriptors -----------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        return GENE_NAMES

    @property
    def dim(self) -> int:
        return len(GENE_NAMES)

    def ranges(self) -> tuple[GeneRange, ...]:
        return tuple(getattr(self, n) for n in GENE_NAMES)

    @cached_property
    def _bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """(low, high, log_mask), computed once, read-only."""
        lo = np.array([g.low for g in self.ranges()], dtype=np.float64)
        hi = np.array([g.high for g in self.ranges()], dtype=np.float64)
        lg = np.array([g.log for g in self.ranges()], dtype=bool)
        for a in (lo, hi, lg):
            a.setflags(write=False)
        return lo, hi, lg

    @property
    def low(self) -> NDArray[np.float64]:
        return self._bounds[0].copy()

    @property
    def high(self) -> NDArray[np.float64]:
        return self._bounds[1].copy()

    @property
    def log_mask(self) -> NDArray[np.bool_]:
        return self._bounds[2].copy()

    # -- mapping ---------------------------------------------------------------
    def contains(self, gains: Gains) -> bool:
        v = gains.as_array()
        return bool(np.all((v >= self.low) & (v <= self.high)))

    def to_unit(self, gains: Gains | ArrayLike) -> NDArray[np.float64]:
        """Physical values -> normalised ``[0, 1]`` coordinates (not clipped)."""
        v = gains.as_array() if isinstance(gains, Gains) else np.asarray(gains, dtype=np.float64)
        if v.shape[-1] != self.dim:
            raise ValueError(f"to_unit needs a last axis of length {self.dim} (got {v.shape})")
        lo, hi, lg = self._bounds
        with np.errstate(divide="ignore", invalid="ignore"):
            lin = (v - lo) / (hi - lo)
            logu = np.log(v / lo) / np.log(hi / lo)
        return np.where(lg, logu, lin)

    def from_unit_array(self, u: ArrayLike) -> NDArray[np.float64]:
        """Normalised coordinates (clipped to [0, 1]) -> physical values."""
        uu = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
        if uu.shape[-1] != self.dim:
            raise ValueError(f"from_unit needs a last axis of length {self.dim} (got {uu.shape})")
        lo, hi, lg = self._bounds
        lin = lo + uu * (hi - lo)
        logv = lo * np.exp(uu * np.log(hi / lo))
        v = np.where(lg, logv, lin)
        return np.clip(v, lo, hi)

    def from_unit(self, u: ArrayLike) -> Gains:
        """One normalised point (shape (5,)) -> ``Gains``."""
        arr = np.asarray(u, dtype=np.float64)
        if arr.shape != (self.dim,):
            raise ValueError(f"from_unit needs shape ({self.dim},) (got {arr.shape})")
        return Gains.from_array(self.from_unit_array(arr))

    # -- sampling --------------------------------------------------------------
    def sample_unit(self, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
        """``n`` points uniform in ``[0, 1)^5`` (log-uniform for log genes)."""
        if n < 0:
            raise ValueError(f"n must be >= 0 (got {n})")
        return rng.random((n, self.dim))

    def sample(self, rng: np.random.Generator, n: int) -> list[Gains]:
        return [self.from_unit(u) for u in self.sample_unit(rng, n)]


# ---- the commissioning objective's genes: the five gains and the feedforward ------------------------

#: the feedforward genes (firmware parameters by name): velocity feedforward (1 = the reference
#: speed straight into the speed command) and acceleration feedforward [A per m/s^2] (m / K_F: the
#: current the reference acceleration needs)
FF_GENE_NAMES: tuple[str, ...] = ("kvff", "kaff_a_per_m_s2")


@dataclass(frozen=True)
class FFGains(Gains):
    """The five gains and the two feedforward gains (each finite and >= 0; the firmware's table
    takes kvff in [0, 2] and kaff_a_per_m_s2 in [0, 1000])."""

    kvff: float = 0.0
    kaff_a_per_m_s2: float = 0.0

    def __post_init__(self) -> None:
        Gains.__post_init__(Gains(*(getattr(self, n) for n in GENE_NAMES)))  # the five as Gains checks them
        for n in GENE_NAMES:
            object.__setattr__(self, n, float(getattr(self, n)))
        for n in FF_GENE_NAMES:
            v = getattr(self, n)
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise ValueError(f"FFGains.{n} must be a number (got {v!r})") from None
            if not (math.isfinite(fv) and fv >= 0.0):
                raise ValueError(f"FFGains.{n} must be finite and >= 0 (got {v!r})")
            object.__setattr__(self, n, fv)

    def base(self) -> Gains:
        """The five gains alone."""
        return Gains(*(getattr(self, n) for n in GENE_NAMES))

    def as_array(self) -> NDArray[np.float64]:
        return np.array([getattr(self, n) for n in (*GENE_NAMES, *FF_GENE_NAMES)], dtype=np.float64)

    def as_dict(self) -> dict[str, float]:
        return {n: getattr(self, n) for n in (*GENE_NAMES, *FF_GENE_NAMES)}

    @classmethod
    def from_array(cls, a: ArrayLike) -> FFGains:
        arr = np.asarray(a, dtype=np.float64)
        if arr.shape != (7,):
            raise ValueError(f"FFGains.from_array needs shape (7,) (got {arr.shape})")
        return cls(*(float(v) for v in arr))


def gains_from_dict(d: Mapping[str, float]) -> Gains:
    """Gains, or FFGains when the feedforward genes are there."""
    if any(k in d for k in FF_GENE_NAMES):
        return FFGains(**{k: float(v) for k, v in d.items()})
    return Gains.from_dict(d)


@dataclass(frozen=True)
class FFGainSpace(GainSpace):
    """GainSpace with the feedforward genes (linear, from 0: no feedforward is a valid choice).
    Defaults: kvff 0 to 1.2 (1 is the exact velocity feedforward of a rigid axis), kaff 0 to
    0.5 A/(m/s^2) (m / K_F = 0.157 for realistic's 14.9 kg on 94.9 N/A: up to a 30 kg payload
    with a factor 1.5 left)."""

    kvff: GeneRange = GeneRange(0.0, 1.2)
    kaff_a_per_m_s2: GeneRange = GeneRange(0.0, 0.5)

    def __post_init__(self) -> None:
        GainSpace(**{n: getattr(self, n) for n in GENE_NAMES})  # the five checked as GainSpace does
        for n in FF_GENE_NAMES:
            g = getattr(self, n)
            if not isinstance(g, GeneRange) or g.log:
                raise ValueError(f"FFGainSpace.{n} must be a linear GeneRange (got {g!r})")
            lo, hi = float(g.low), float(g.high)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
                raise ValueError(f"FFGainSpace.{n}: needs 0 <= low < high, both finite (got {lo}, {hi})")

    @property
    def names(self) -> tuple[str, ...]:
        return (*GENE_NAMES, *FF_GENE_NAMES)

    @property
    def dim(self) -> int:
        return len(GENE_NAMES) + len(FF_GENE_NAMES)

    def ranges(self) -> tuple[GeneRange, ...]:
        return tuple(getattr(self, n) for n in self.names)

    def from_unit_array(self, u: ArrayLike) -> NDArray[np.float64]:
        with np.errstate(divide="ignore", invalid="ignore"):  # log of a zero low end: unused (linear genes)
            return super().from_unit_array(u)

    def from_unit(self, u: ArrayLike) -> FFGains:
        arr = np.asarray(u, dtype=np.float64)
        if arr.shape != (self.dim,):
            raise ValueError(f"from_unit needs shape ({self.dim},) (got {arr.shape})")
        return FFGains.from_array(self.from_unit_array(arr))


@dataclass(frozen=True)
class DriveGainSet(FFGains):
    """A gain file's set (a commissioning tune's best_gains.json): the five gains, the feedforward
    and the other drive parameters it carries by name (the placed filters, ``i_filt1_*``...), so
    that ``Rig.set_gains`` writes them all as one set and ``frf.LinearModel`` models them."""

    params: tuple[tuple[str, float], ...] = ()

    def as_dict(self) -> dict[str, float]:
        return {**FFGains.as_dict(self), **dict(self.params)}
