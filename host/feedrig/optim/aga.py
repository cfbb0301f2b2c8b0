"""The paper's adaptive genetic algorithm (AGA) as an ask/tell optimiser.

Real-coded individuals in normalised coordinates (see ``space.GainSpace``).
One generation (docs/tuning.md, "AGA as implemented"):

1. rank the evaluated population by fitness (stable sort, best first);
2. keep the best individual unchanged (elitism);
3. replace the ``n_replace = round(replace_fraction * N)`` lowest-fitness
   individuals by new uniform random ones;
4. the mating pool is the ``N - 1 - n_replace`` best-ranked individuals (the
   best included, so its genes also spread); pair adjacent ranks (1st with
   2nd, 3rd with 4th, ...; an odd last one stays unpaired); cross a pair with
   probability ``P_c`` (F = the higher fitness of the two) by swapping one
   contiguous segment of genes, uniform over all segments of length 1..D-1;
5. mutate each gene of each pool member with probability ``P_m`` (F = that
   member's own fitness before crossover) by a uniform value in its range.

Random draws are made in a fixed count and order per generation, so the same
seed gives the same run bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .base import PopulationOptimiser
from .space import GainSpace

__all__ = [
    "VARIANTS",
    "Variant",
    "AGAConfig",
    "AGA",
    "sigmoid_s",
    "crossover_probability",
    "mutation_probability",
    "contiguous_segments",
    "segment_crossover",
]

Variant = Literal["aga", "aga-prose", "ga"]
VARIANTS: tuple[str, ...] = ("aga", "aga-prose", "ga")

#: Relative tolerance under which ``F_max - F_avg`` counts as zero.
_SPAN_RTOL = 1e-12


def _check_variant(variant: str) -> None:
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS} (got {variant!r})")


def _degenerate(f_avg: float, f_max: float) -> bool:
    span = f_max - f_avg
    return not (span > _SPAN_RTOL * max(abs(f_max), abs(f_avg), 1e-300))


def sigmoid_s(f: float, f_avg: float, f_max: float, a: float) -> float:
    """``s = 1 / (1 + exp(a * ((F - F_avg)/(F_max - F_avg) - 1/2)))``.

    Guard: when ``F_max - F_avg`` is zero (to a relative 1e-12: the whole
    population has one fitness) the normalised position is taken as 0, i.e. the
    ``F = F_avg`` end of the ``F >= F_avg`` branch: ``s = 1/(1 + exp(-a/2))``.
    The position is clipped to [0, 1].
    """
    if _degenerate(f_avg, f_max):
        x = 0.0
    else:
        x = min(1.0, max(0.0, (f - f_avg) / (f_max - f_avg)))
    z = a * (x - 0.5)
    if z > 700.0:
        return 0.0
    return 1.0 / (1.0 + math.exp(z))


def _below_average(f: float, f_avg: float, f_max: float) -> bool:
    return (not _degenerate(f_avg, f_max)) and f < f_avg


def crossover_probability(
    f: float,
    f_avg: float,
    f_max: float,
    *,
    variant: str = "aga",
    pc_min: float = 0.6,
    pc_max: float = 0.9,
    a1: float = 10.0,
) -> float:
    """P_c for a pair whose higher fitness is ``f``.

    aga (printed):  F >= F_avg: (pc_max - pc_min) * s + pc_min;  F < F_avg: pc_min.
    aga-prose:      F >= F_avg: (pc_max - pc_min) * (1 - s) + pc_min;  F < F_avg: pc_min.
    ga:             (pc_min + pc_max) / 2.
    """
    _check_variant(variant)
    if variant == "ga":
        return 0.5 * (pc_min + pc_max)
    if _below_average(f, f_avg, f_max):
        return pc_min
    s = sigmoid_s(f, f_avg, f_max, a1)
    w = s if variant == "aga" else 1.0 - s
    return (pc_max - pc_min) * w + pc_min


def mutation_probability(
    f: float,
    f_avg: float,
    f_max: float,
    *,
    variant: str = "aga",
    pm_min: float = 0.01,
    pm_max: float = 0.1,
    a2: float = 10.0,
) -> float:
    """P_m for an individual of fitness ``f``.

    aga (printed):  F >= F_avg: (pm_min - pm_max) * s + pm_max;  F < F_avg: pm_max.
    aga-prose:      F >= F_avg: (pm_min - pm_max) * (1 - s) + pm_max;  F < F_avg: pm_max.
    ga:             (pm_min + pm_max) / 2.
    """
    _check_variant(variant)
    if variant == "ga":
        return 0.5 * (pm_min + pm_max)
    if _below_average(f, f_avg, f_max):
        return pm_max
    s = sigmoid_s(f, f_avg, f_max, a2)
    w = s if variant == "aga" else 1.0 - s
    return (pm_min - pm_max) * w + pm_max


def contiguous_segments(dim: int) -> list[tuple[int, int]]:
    """All contiguous gene segments ``[start, stop)`` of length 1..dim-1, in
    order of start then length.  (Swapping all ``dim`` genes would only swap
    the two parents, so it is left out.)"""
    if dim < 2:
        raise ValueError(f"dim must be >= 2 (got {dim})")
    return [(s, s + n) for s in range(dim) for n in range(1, dim - s + 1) if n < dim]


def segment_crossover(
    a: NDArray[np.float64], b: NDArray[np.float64], start: int, stop: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Swap genes ``[start, stop)`` of ``a`` and ``b``; returns new arrays."""
    if not (0 <= start < stop <= a.shape[0]) or a.shape != b.shape:
        raise ValueError(f"bad segment [{start}, {stop}) for genes of shape {a.shape}")
    a2, b2 = a.copy(), b.copy()
    a2[start:stop] = b[start:stop]
    b2[start:stop] = a[start:stop]
    return a2, b2


@dataclass(frozen=True)
class AGAConfig:
    """Settings of the AGA; see docs/tuning.md for the reasons of the defaults."""

    variant: str = "aga"
    population: int = 50
    generations: int = 100
    pc_min: float = 0.6
    pc_max: float = 0.9
    pm_min: float = 0.01
    pm_max: float = 0.1
    a1: float = 10.0
    a2: float = 10.0
    replace_fraction: float = 0.2
    target_fitness: float | None = None
    max_evaluations: int | None = None
    #: with ``max_evaluations``: end at the last whole generation that fits (the paper study's
    #: rule, ``feedrig reproduce``) instead of using the budget exactly (the last one cut short)
    whole_generations: bool = False

    def __post_init__(self) -> None:
        _check_variant(self.variant)
        if not isinstance(self.population, int) or self.population < 4:
            raise ValueError(f"AGAConfig.population must be an integer >= 4 (got {self.population!r})")
        if not isinstance(self.generations, int) or self.generations < 0:
            raise ValueError(f"AGAConfig.generations must be an integer >= 0 (got {self.generations!r})")
        for name in ("pc_min", "pc_max", "pm_min", "pm_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ValueError(f"AGAConfig.{name} must be in [0, 1] (got {v})")
        if not self.pc_min <= self.pc_max:
            raise ValueError(
                f"AGAConfig.pc_min must be <= pc_max (got {self.pc_min} > {self.pc_max})"
            )
        if not self.pm_min <= self.pm_max:
            raise ValueError(
                f"AGAConfig.pm_min must be <= pm_max (got {self.pm_min} > {self.pm_max})"
            )
        for name in ("a1", "a2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"AGAConfig.{name} must be finite and > 0 (got {v})")
        if not (0.0 <= self.replace_fraction < 1.0):
            raise ValueError(
                f"AGAConfig.replace_fraction must be in [0, 1) (got {self.replace_fraction})"
            )
        if self.population - 1 - self.n_replace < 2:
            raise ValueError(
                "AGAConfig.replace_fraction leaves fewer than 2 individuals to pair "
                f"(population {self.population}, replaced {self.n_replace}); must be in "
                f"[0, {(self.population - 3) / self.population:.3f}]"
            )

    @property
    def n_replace(self) -> int:
        return int(round(self.replace_fraction * self.population))

    @property
    def pool_size(self) -> int:
        return self.population - 1 - self.n_replace


class AGA(PopulationOptimiser):
    """Adaptive genetic algorithm (variants "aga", "aga-prose", "ga")."""

    def __init__(
        self,
        space: GainSpace,
        rng: np.random.Generator,
        config: AGAConfig | None = None,
    ) -> None:
        cfg = AGAConfig() if config is None else config
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator (got {type(rng).__name__})")
        super().__init__(
            space,
            batch_size=cfg.population,
            max_generations=cfg.generations,
            target_fitness=cfg.target_fitness,
            max_evaluations=cfg.max_evaluations,
            whole_generations=cfg.whole_generations,
        )
        self.config = cfg
        self.name = cfg.variant
        self.rng = rng
        self._segments = contiguous_segments(space.dim)
        self.population: NDArray[np.float64] | None = None
        self.fitness: NDArray[np.float64] | None = None
        #: per-generation statistics of the operators (for tests / diagnostics)
        self.last_operators: dict[str, object] = {}

    def rates(self, f: float, f_avg: float, f_max: float) -> tuple[float, float]:
        """``(P_c, P_m)`` at fitness ``f`` under this configuration."""
        c = self.config
        return (
            crossover_probability(
                f, f_avg, f_max, variant=c.variant, pc_min=c.pc_min, pc_max=c.pc_max, a1=c.a1
            ),
            mutation_probability(
                f, f_avg, f_max, variant=c.variant, pm_min=c.pm_min, pm_max=c.pm_max, a2=c.a2
            ),
        )

    def _propose(self) -> NDArray[np.float64]:
        c = self.config
        n, d = c.population, self.space.dim
        if self.population is None or self.fitness is None:
            return self.space.sample_unit(self.rng, n)
        order = np.argsort(-self.fitness, kind="stable")
        ranked = self.population[order]
        ranked_f = self.fitness[order]
        f_avg = float(np.mean(self.fitness))
        f_max = float(np.max(self.fitness))
        elite = ranked[0].copy()
        pool = ranked[: c.pool_size].copy()
        pool_f = ranked_f[: c.pool_size].copy()

        crossed: list[tuple[int, int, int, int]] = []
        for i in range(0, c.pool_size - 1, 2):
            u = float(self.rng.random())
            k = int(self.rng.integers(len(self._segments)))
            pc, _ = self.rates(float(max(pool_f[i], pool_f[i + 1])), f_avg, f_max)
            if u < pc:
                start, stop = self._segments[k]
                pool[i], pool[i + 1] = segment_crossover(pool[i], pool[i + 1], start, stop)
                crossed.append((i, i + 1, start, stop))

        mutated = 0
        for j in range(c.pool_size):
            draws = self.rng.random(d)
            vals = self.rng.random(d)
            _, pm = self.rates(float(pool_f[j]), f_avg, f_max)
            mask = draws < pm
            pool[j, mask] = vals[mask]
            mutated += int(mask.sum())

        fresh = self.space.sample_unit(self.rng, c.n_replace)
        self.last_operators = {
            "f_avg": f_avg,
            "f_max": f_max,
            "crossed": crossed,
            "mutated_genes": mutated,
            "elite": elite.copy(),
            "replaced": ranked[c.population - c.n_replace :].copy(),
            "fresh": fresh.copy(),
        }
        return np.vstack([elite[None, :], pool, fresh])

    def _update(self, population: NDArray[np.float64], fitness: NDArray[np.float64]) -> None:
        self.population = population.copy()
        self.fitness = fitness.copy()
