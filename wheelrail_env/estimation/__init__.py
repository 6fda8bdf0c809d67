"""The estimation layer: Kalman-Bucy filters designed on the physics layer's linear models, the multiple-model
bank that runs them over many wheelsets, the normalised RMS residuals, and the IMM.

:mod:`.filters` (design), :mod:`.bank` (the bank, batched and streaming), :mod:`.residuals` (the moving
normalised RMS), :mod:`.imm` (the interacting multiple-model estimator) and :mod:`.kalman` (the compiled
Kalman kernels that bank and IMM share). Imports only the physics layer below it.
"""

from .bank import BankOutput, FilterBank
from .filters import BankSetup, DesignPoint, KalmanBucyFilter, bank_designs, design_bank, design_filter, paper_designs
from .imm import AdhesionEstimate, IMMEstimator, IMMOutput, ModelPeaks, estimate_adhesion

__all__ = [
    "AdhesionEstimate",
    "BankOutput",
    "BankSetup",
    "DesignPoint",
    "FilterBank",
    "IMMEstimator",
    "IMMOutput",
    "KalmanBucyFilter",
    "ModelPeaks",
    "bank_designs",
    "design_bank",
    "design_filter",
    "estimate_adhesion",
    "paper_designs",
]
