"""Correction models: how the point-cloud prediction V_pc is mapped to the vibration the IMU will feel.

Every model is causal — a prediction made at an update uses only observations made up to it —
and runs side by side in :class:`CorrectionSuite` (one per :class:`~roughsense.core.estimator.Estimator`):

========== ========================================================================================
code       model
========== ========================================================================================
pc         V_pc alone (no correction)
paper      the paper's global line ``alpha V_pc + beta`` by RLS (Eqs. 4-7; :mod:`roughsense.core.rls`)
footprint  the same line on the footprint V_pc (mean under the rover's wheels at its heading)
regression RLS on several regressors (V_pc, footprint mean / max, optionally slope, speed; + 1)
kriging    the paper's line plus its residuals kriged from nearby observed cells
full       the regression plus its residuals kriged from nearby observed cells
========== ========================================================================================

``roughsense`` (the default published model) is the self-check over them
(:mod:`~roughsense.core.models.selfcheck`): per distance band, the model with the lowest
discounted error on the cells observed so far — V_pc alone until there is evidence.
"""

from __future__ import annotations

from enum import IntEnum


class Model(IntEnum):
    """Codes of the ``model`` layer: which correction a cell's V_corrected came from."""

    PC = 0
    PAPER = 1
    FOOTPRINT = 2
    REGRESSION = 3
    KRIGING = 4
    FULL = 5

    @property
    def key(self) -> str:
        return self.name.lower()


MODEL_LABELS = {
    Model.PC: "V_pc alone",
    Model.PAPER: "paper: alpha V_pc + beta",
    Model.FOOTPRINT: "footprint line",
    Model.REGRESSION: "regression (RLS, several regressors)",
    Model.KRIGING: "paper line + kriged residuals",
    Model.FULL: "regression + kriged residuals",
}

__all__ = ["MODEL_LABELS", "CorrectionSuite", "Model"]


def __getattr__(name: str):
    # the suite imports numba and the kriging (~0.2 s): only where it is used, not wherever a
    # model code or label is read (viz.colors, the evaluation tables, notebooks)
    if name == "CorrectionSuite":
        from roughsense.core.models.suite import CorrectionSuite

        return CorrectionSuite
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
