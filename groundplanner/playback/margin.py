"""Calibrated energy margin of the check (issue 15, item 6).

A vehicle calibrated on flight logs carries the held-out relative errors of the mission-view
prediction (``[margin].relative_errors``: e = (measured - predicted) / predicted on flights the
calibration did not fit, groundplanner.logs.replay). For a mission whose playback predicts E:

- energy at confidence P: E (1 + q_P), q_P the split-conformal quantile of the errors, the
  ceil(P (n + 1))-th smallest of the n errors: a new flight from the same population uses at
  most that with probability >= P (Vovk et al., split conformal prediction). When
  ceil(P (n + 1)) > n the errors cannot support P and the energy at P is unknown;
- p_exceed_usable: the conformal estimate (k + 1) / (n + 1) of the probability that the flight
  uses more than the battery's usable energy, k the number of errors e > usable / E - 1.

The GO / NO-GO energy rule is then the energy at confidence against the budget (usable minus
reserve). Without a calibration the margin is unknown: the rule is the nominal energy against the
budget, and the check says so. Several energy rules (this one, and any other that raises the
energy a check must plan for) combine by ``decide``: the largest energy decides, and
``verdict_basis`` names its rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..energy.battery import Battery
from ..errors import InputError

DEFAULT_CONFIDENCE = 0.95

#: names of the energy rules (``verdict_basis``)
BASIS_CONFIDENCE = "energy_at_confidence"
BASIS_NOMINAL = "nominal_energy_margin_unknown"
#: the planner predicts more than the playback (pipeline.judge_with_planner): that energy decides
BASIS_MISMATCH = "planner_playback_mismatch"


def check_confidence(p: float, where: str = "--confidence") -> float:
    if not (isinstance(p, (int, float)) and math.isfinite(p) and 0.0 < p < 1.0):
        raise InputError(f"confidence must be a probability strictly between 0 and 1, got {p}", where=where)
    return float(p)


def conformal_quantile(errors, p: float) -> float | None:
    """The ceil(p (n + 1))-th smallest of errors (n,), or None when that rank exceeds n."""
    e = np.sort(np.asarray(errors, dtype=float))
    n = len(e)
    k = math.ceil(p * (n + 1))
    if n == 0 or k > n:
        return None
    return float(e[k - 1])


@dataclass(frozen=True)
class MarginResult:
    """The margin's figures for one predicted energy (report.json ``check.*`` keys)."""

    confidence: float
    energy_at_confidence_j: float | None
    p_exceed_usable: float | None
    margin_source: str | None
    relative_error_quantile: float | None
    n_errors: int
    note: str | None = None

    @property
    def known(self) -> bool:
        return self.energy_at_confidence_j is not None

    def to_dict(self) -> dict:
        return {"confidence": self.confidence, "energy_at_confidence_j": self.energy_at_confidence_j,
                "p_exceed_usable": self.p_exceed_usable, "margin_source": self.margin_source,
                "margin_relative_error": self.relative_error_quantile, "margin_flights": self.n_errors}


def assess(energy_j: float, battery: Battery, margin, confidence: float = DEFAULT_CONFIDENCE) -> MarginResult:
    """Figures of the margin for predicted ``energy_j`` (module docstring); ``margin`` is the
    vehicle's EnergyMargin or None."""
    p = check_confidence(confidence)
    if margin is None or not getattr(margin, "relative_errors", None):
        return MarginResult(p, None, None, None, None, 0,
                            note="the energy margin is unknown: the vehicle has no calibration from flight "
                                 "logs, so the verdict rests on the nominal energy")
    e = np.asarray(margin.relative_errors, dtype=float)
    n = len(e)
    q = conformal_quantile(e, p)
    source = margin.source or f"{n} held-out flights"
    usable = battery.usable_j
    k = int(np.sum(energy_j * (1.0 + e) > usable)) if energy_j > 0 else 0
    p_exceed = (k + 1) / (n + 1)
    if q is None:
        need = math.ceil(p / (1 - p)) if p < 1 else n + 1
        return MarginResult(p, None, p_exceed, source, None, n,
                            note=f"the calibration's {n} held-out flights cannot support confidence "
                                 f"{100 * p:g} % (at least {need} are needed)")
    return MarginResult(p, float(energy_j * (1.0 + q)), p_exceed, source, q, n)


def decide(candidates: list[tuple[str, float]], budget_j: float) -> tuple[str, float, bool]:
    """The stricter of several energy rules: (basis, energy_j, within budget) of the rule with
    the largest energy."""
    basis, energy = max(candidates, key=lambda c: c[1])
    return basis, float(energy), bool(energy <= budget_j)
