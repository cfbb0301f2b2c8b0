"""The sizes and settings of a reproduction run."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from datetime import datetime
from pathlib import Path
from typing import Any

from feedrig.reproduce.paper import ALGORITHMS
from feedrig.tuning import default_budget
from feedrig.tuning_outputs import unused_path

__all__ = ["ReproduceConfig", "QUICK", "default_out_dir", "config_with"]


@dataclass(frozen=True)
class ReproduceConfig:
    """The sizes and settings of a reproduction run."""

    rig: str = "paper-flexible"  # the flexible rig of studies 1-5 (a name or a rig file)
    rigid_rig: str = "paper-rigid"
    link: str = "linked"
    seed: int = 0  # rig noise seed; the optimiser seeds are seed, seed + 1, ...
    step_amplitude_m: float = 0.1
    step_duration_s: float = 0.1
    sine_frequency_hz: float = 25.0
    sine_amplitude_m: float = 0.05
    sine_duration_s: float = 0.2
    payloads_kg: tuple[float, ...] = (0.0, 10.0, 20.0)
    payload_gain_set: str = "aga_rigid_flexible"
    seeds: int = 30
    population: int = 20
    generations: int = 99
    algorithms: tuple[str, ...] = ALGORITHMS
    cmaes_population: int | None = None  # None: cma's default 4 + floor(3 ln 5) = 8
    reach: float | None = None  # None: the pooled median of all runs' best fitness
    workers: int = 1
    current_limits_a: tuple[float, ...] = (math.inf, 1000.0, 300.0, 100.0)
    payload_limit_a: float | None = 300.0  # study 3's sensitivity repeat; None: none
    quick: bool = False
    #: study 4's optimiser runs on a Dask cluster: a scheduler address or file, or a distributed.Client
    #: (None: this machine's worker processes); the result does not depend on it
    dask: Any = None

    @property
    def budget(self) -> int:
        """Evaluations per optimiser run: population x (generations + 1) (:func:`feedrig.tuning.default_budget`)."""
        return default_budget(self.population, self.generations)


#: the --quick sizes (the tests): every study, tiny optimiser budget
QUICK: dict[str, Any] = {"seeds": 3, "population": 8, "generations": 3, "current_limits_a": (math.inf, 300.0)}


def default_out_dir(root: str | os.PathLike[str] = "runs") -> Path:
    """``runs/reproduce-<YYYYmmdd-HHMMSS>`` (``-2``, ``-3``... if taken)."""
    return unused_path(Path(root) / f"reproduce-{datetime.now().strftime('%Y%m%d-%H%M%S')}")



def config_with(cfg: ReproduceConfig, **kw: Any) -> ReproduceConfig:
    return replace(cfg, **{k: v for k, v in kw.items() if v is not None})

