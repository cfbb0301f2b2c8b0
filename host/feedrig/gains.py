"""The five servo gains of the paper's axis: the individual E = [K_i, T_i, K_v, T_v, K_p]
(names ki, ti_s, kv, tv_s, kp), and the paper's Table 3 sets.

The bottom of the host's layers with :mod:`feedrig.errors`: the rig stages a :class:`Gains`,
the optimisers (:mod:`feedrig.optim`) search over them; neither depends on the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["GENE_NAMES", "Gains", "PAPER_TABLE3"]

GENE_NAMES: tuple[str, ...] = ("ki", "ti_s", "kv", "tv_s", "kp")


@dataclass(frozen=True)
class Gains:
    """One set of servo gains; every value finite and > 0."""

    ki: float
    ti_s: float
    kv: float
    tv_s: float
    kp: float

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise ValueError(f"Gains.{f.name} must be a number (got {v!r})") from None
            if not (math.isfinite(fv) and fv > 0.0):
                raise ValueError(f"Gains.{f.name} must be finite and > 0 (got {v!r})")
            object.__setattr__(self, f.name, fv)

    def as_array(self) -> NDArray[np.float64]:
        """``[ki, ti_s, kv, tv_s, kp]`` as a float64 array."""
        return np.array([self.ki, self.ti_s, self.kv, self.tv_s, self.kp], dtype=np.float64)

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        return (self.ki, self.ti_s, self.kv, self.tv_s, self.kp)

    @classmethod
    def from_array(cls, a: ArrayLike) -> Gains:
        arr = np.asarray(a, dtype=np.float64)
        if arr.shape != (5,):
            raise ValueError(f"Gains.from_array needs shape (5,) (got {arr.shape})")
        return cls(*(float(v) for v in arr))

    def as_dict(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in GENE_NAMES}

    @classmethod
    def from_dict(cls, d: Mapping[str, float]) -> Gains:
        missing = [n for n in GENE_NAMES if n not in d]
        extra = [k for k in d if k not in GENE_NAMES]
        if missing or extra:
            raise ValueError(
                f"Gains.from_dict needs exactly the keys {GENE_NAMES} "
                f"(missing {missing}, unknown {extra})"
            )
        return cls(**{n: float(d[n]) for n in GENE_NAMES})


#: The three gain sets of the paper's Table 3.
PAPER_TABLE3: dict[str, Gains] = {
    "non_optimized": Gains(13.453, 0.005133, 261.67, 0.0012, 208.333),
    "ga_control_model": Gains(30.625, 0.1218, 356.6174, 0.99377, 91.853),
    "aga_rigid_flexible": Gains(13.3089, 0.7258, 442.5840, 0.0251, 340.4312),
}
