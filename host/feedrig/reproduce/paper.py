"""The paper's data: Table 3's gain sets by name, the algorithms compared, and what the paper
reports (its figures, read from the text) beside which every study puts this model's."""

from __future__ import annotations

from typing import Any

__all__ = ["GAIN_SETS", "GAIN_LABELS", "ALGORITHMS", "ALG_LABELS", "PAPER", "OVERSHOOT_FLOOR_PCT"]

GAIN_SETS: tuple[str, ...] = ("non_optimized", "ga_control_model", "aga_rigid_flexible")
GAIN_LABELS: dict[str, str] = {
    "non_optimized": "non-optimised",
    "ga_control_model": "GA, control model",
    "aga_rigid_flexible": "AGA, rigid-flexible",
}
#: the algorithms of study 4; the first (the traditional GA) is the reference of the rank tests
ALGORITHMS: tuple[str, ...] = ("ga", "aga", "aga-prose", "cmaes", "de")
ALG_LABELS: dict[str, str] = {
    "ga": "traditional GA", "aga": "AGA (printed rates)", "aga-prose": "AGA (prose rates)",
    "cmaes": "CMA-ES", "de": "differential evolution",
}

#: What the paper reports (its ADAMS rigid-flexible model; not published).
PAPER: dict[str, Any] = {
    "source": 'Yang et al., "A New Performance Optimization Method for Linear Motor Feeding System", '
              "Actuators 2023, 12(6), 233",
    "model": "ADAMS rigid-flexible co-simulation model (unpublished); figures read from the text",
    "fig16_step": {
        "step_m": 0.1,
        "gain_sets": {
            "non_optimized": {"settling_time_s": 0.035, "overshoot_pct": 27.0},
            "ga_control_model": {"settling_time_s": 0.027, "overshoot_pct": 69.0},
            "aga_rigid_flexible": {"settling_time_s": 0.020, "overshoot_pct": 13.0},
        },
        "note": "the abstract pairs 13 % and 27 % the other way round (non-optimised 13 %, AGA 27 %?)",
    },
    "fig18_sine": {
        "frequency_hz": 25.0, "amplitude_m": 0.05,
        "statements": [
            "the non-optimised system has a large following error and peak overshoot",
            "the control-model-optimised system responds faster but overshoots the peak",
            "the AGA rigid-flexible-optimised system has no peak overshoot and is faster",
        ],
    },
    "fig20_payload": {
        "payloads_kg": [0.0, 10.0, 20.0], "step_m": 0.1, "gain_set": "aga_rigid_flexible",
        "statement": "the displacement response becomes slower and the vibration increases as the load increases",
    },
    "aga_vs_ga": {
        "runs": 100, "mean_best_fitness": {"aga": 18.436, "ga": 16.896},
        "population": None, "generations": None, "gene_ranges": None,
        "note": "population, generation count and gene ranges are not given",
    },
}

#: a peak above the reference amplitude by more than this fraction counts as an overshoot
#: the step study's peak "overshoots" when above this [%] (numerical floor, not a claim)
OVERSHOOT_FLOOR_PCT = 1.0

