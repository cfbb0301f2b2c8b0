"""The paper's studies on this project's model, each beside the paper's own figures.

``feedrig reproduce`` (:mod:`feedrig.commands.reproduce`) runs

1. **step** -- Table 3's three gain sets as 0.1 m steps on ``paper-rigid`` and on
   the flexible rig: settling time and overshoot on the encoder and on the
   interferometer, beside Fig. 16;
2. **sine** -- the same gain sets on the 25 Hz, 50 mm sine of Fig. 18: amplitude
   ratio, phase lag, peak tracking error, whether the peak overshoots the
   reference amplitude;
3. **payload** -- 0, 10 and 20 kg with the AGA rigid-flexible gains on the
   flexible rig as 0.1 m steps (Figs. 20/21): does the response get slower and
   the vibration larger with the payload?
4. **optimisers** -- the AGA (both readings of its adaptive rates) against the
   traditional GA, with CMA-ES and differential evolution beside them, over N
   seeds at one evaluation budget on the tuner's :class:`~feedrig.tuning.RigEvaluator`
   (Fig. 15 and the 18.436 vs 16.896 mean best fitness);
5. **current limit** -- a sensitivity check (not a fit): study 1's steps on the
   flexible rig with a few current-command limits, since the paper's rigs
   have none and draw kiloamperes;

and writes ``report.md`` with PNG figures, ``results.json`` and CSV files.
Every verdict ("agrees"/"disagrees" with a claim of the paper) is computed
from the numbers by a stated rule (:data:`CLAIMS`), and where the model
disagrees the report gives the likely reason. No parameter of any rig is
tuned to the paper's figures; they come from the paper's unpublished ADAMS
rigid-flexible model.

docs/reproduction.md describes the studies, the definitions and a real run.

The package: :mod:`~feedrig.reproduce.paper` (the paper's data), :mod:`~feedrig.reproduce.config`,
:mod:`~feedrig.reproduce.studies`, :mod:`~feedrig.reproduce.claims` (the verdicts),
:mod:`~feedrig.reproduce.facts` (what a rig is), :mod:`~feedrig.reproduce.figures`,
:mod:`~feedrig.reproduce.files` (CSV/JSON), :mod:`~feedrig.reproduce.report` (report.md from
``templates/report.md.in``) and :mod:`~feedrig.reproduce.run` (the whole run).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names below, for type checkers; at run time each is imported on first use
    from feedrig.metrics import oscillation_pp, peak_overshoot, vibration_metrics
    from feedrig.reproduce.claims import monotone_up, optimiser_claims, payload_claims, sine_claims, step_claims
    from feedrig.reproduce.config import QUICK, ReproduceConfig, config_with, default_out_dir
    from feedrig.reproduce.facts import minimum_current_a, rig_facts
    from feedrig.reproduce.paper import ALG_LABELS, ALGORITHMS, GAIN_LABELS, GAIN_SETS, PAPER
    from feedrig.reproduce.report import payload_reasons, render_report
    from feedrig.reproduce.run import ReproduceInterrupted, reproduce, stderr_progress
    from feedrig.reproduce.studies import (check_optimisers, study_current_limit, study_optimisers, study_payload,
                                           study_sine, study_step)

#: public name -> the module that defines it. Imported when first asked for (PEP 562): the CLI
#: builds `feedrig reproduce`'s options from .config without loading the studies (scipy.stats)
#: or the figures, so every `feedrig` command starts without them.
_WHERE: dict[str, str] = {
    **dict.fromkeys(("oscillation_pp", "peak_overshoot", "vibration_metrics"), "feedrig.metrics"),
    **dict.fromkeys(("monotone_up", "optimiser_claims", "payload_claims", "sine_claims", "step_claims"),
                    "feedrig.reproduce.claims"),
    **dict.fromkeys(("QUICK", "ReproduceConfig", "config_with", "default_out_dir"), "feedrig.reproduce.config"),
    **dict.fromkeys(("minimum_current_a", "rig_facts"), "feedrig.reproduce.facts"),
    **dict.fromkeys(("ALG_LABELS", "ALGORITHMS", "GAIN_LABELS", "GAIN_SETS", "PAPER"), "feedrig.reproduce.paper"),
    **dict.fromkeys(("payload_reasons", "render_report"), "feedrig.reproduce.report"),
    **dict.fromkeys(("ReproduceInterrupted", "reproduce", "stderr_progress"), "feedrig.reproduce.run"),
    **dict.fromkeys(("check_optimisers", "study_current_limit", "study_optimisers", "study_payload", "study_sine",
                     "study_step"), "feedrig.reproduce.studies"),
}


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(where), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))


__all__ = [
    "ReproduceInterrupted",
    "PAPER",
    "GAIN_SETS",
    "GAIN_LABELS",
    "ALGORITHMS",
    "ALG_LABELS",
    "ReproduceConfig",
    "QUICK",
    "default_out_dir",
    "config_with",
    "study_step",
    "study_sine",
    "study_payload",
    "study_optimisers",
    "study_current_limit",
    "reproduce",
    "peak_overshoot",
    "oscillation_pp",
    "vibration_metrics",
    "minimum_current_a",
    "rig_facts",
    "check_optimisers",
    "step_claims",
    "sine_claims",
    "payload_claims",
    "optimiser_claims",
    "monotone_up",
    "payload_reasons",
    "render_report",
    "stderr_progress",
]
