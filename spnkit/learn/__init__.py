"""Parameter learning: hard EM, soft EM and gradient training of compiled networks.

Entry point :func:`fit` (also ``CompiledSPN.fit``). The E step is a pure function
returning additive statistics (:func:`e_step` -> :class:`EMStats`), the M step
applies them (:func:`m_step`), so training can run over chunks of data or be
distributed by mapping ``e_step`` and reducing with ``+``.
"""

from .checkpoint import load_state, save_state
from .data import ArrayChunks, NpyChunks
from .em import e_step, m_step
from .fit import DGSM_HARD_EM, METHODS, fit
from .gradient import Adam, log_weight_gradient
from .history import EarlyStopping, FitHistory, IterationInfo
from .smoothing import normalize_segments, smoothing_at
from .stats import EMStats

__all__ = [
    "DGSM_HARD_EM",
    "METHODS",
    "Adam",
    "ArrayChunks",
    "EMStats",
    "EarlyStopping",
    "FitHistory",
    "IterationInfo",
    "NpyChunks",
    "e_step",
    "fit",
    "load_state",
    "log_weight_gradient",
    "m_step",
    "normalize_segments",
    "save_state",
    "smoothing_at",
]
