"""Gain search: the space, the paper's AGA, baselines and the ask/tell driver."""

from __future__ import annotations

from .aga import (
    AGA,
    VARIANTS,
    AGAConfig,
    contiguous_segments,
    crossover_probability,
    mutation_probability,
    segment_crossover,
    sigmoid_s,
)
from .base import (
    GenerationRecord,
    LoopOptimiser,
    OptimiserContractError,
    OptimResult,
    Optimiser,
    PopulationOptimiser,
    check_optimiser,
)
from .baselines import CMAES, DifferentialEvolution, matched_budget
from .evaluator import (
    EvalCache,
    EvalRecord,
    EvalResult,
    Progress,
    TuneInterrupted,
    TuneResult,
    run_optimiser,
    scalar_evaluator,
    step_eval_result,
)
from .space import FF_GENE_NAMES, GENE_NAMES, PAPER_TABLE3, FFGains, FFGainSpace, GainSpace, Gains, GeneRange, gains_from_dict

__all__ = [
    "AGA",
    "AGAConfig",
    "CMAES",
    "DifferentialEvolution",
    "EvalCache",
    "EvalRecord",
    "EvalResult",
    "FF_GENE_NAMES",
    "FFGains",
    "FFGainSpace",
    "gains_from_dict",
    "GENE_NAMES",
    "GainSpace",
    "Gains",
    "GeneRange",
    "GenerationRecord",
    "LoopOptimiser",
    "OptimResult",
    "Optimiser",
    "OptimiserContractError",
    "PAPER_TABLE3",
    "PopulationOptimiser",
    "Progress",
    "TuneInterrupted",
    "TuneResult",
    "VARIANTS",
    "check_optimiser",
    "contiguous_segments",
    "crossover_probability",
    "matched_budget",
    "mutation_probability",
    "run_optimiser",
    "scalar_evaluator",
    "segment_crossover",
    "sigmoid_s",
    "step_eval_result",
]
