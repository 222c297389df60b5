"""The four DGSM queries as task functions (classify, novelty, generate, complete)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..metrics import roc  # noqa: F401  (kept importable from here)
from ..model import DGSM, check_polar, entropy


def classify(model: DGSM, polar: Any) -> dict[str, Any]:
    """Class posterior P(y | x), its entropy (nats) and the predicted label per grid."""
    proba = model.predict_proba(polar)
    return {
        "classes": list(model.classes_),
        "proba": proba,
        "entropy": entropy(proba),
        "label": np.asarray(model.classes_)[np.argmax(proba, axis=1)],
    }


def novelty(
    model: DGSM,
    polar: Any,
    novel_polar: Any | None = None,
    quantile: float = 0.05,
) -> dict[str, Any]:
    """Novelty score log sum_y P(y) P(x|y) per grid, a threshold, and ROC/AUC.

    The threshold (for online use) is the ``quantile`` of the TRAINING log-likelihoods
    stored on the model, so it never looks at test data. With ``novel_polar`` given,
    ``polar`` are the known (positive) samples and the ROC/AUC are computed.
    """
    if not 0.0 <= quantile <= 1.0:
        raise ValueError(f"quantile: expected a value in [0, 1], got {quantile}")
    score = model.score_samples(polar)
    threshold = float(np.quantile(model.train_log_likelihood_, quantile))
    out: dict[str, Any] = {
        "score": score,
        "threshold": threshold,
        "is_novel": score < threshold,
    }
    if novel_polar is not None:
        nscore = model.score_samples(novel_polar)
        curve = roc(score, nscore)
        out.update(novel_score=nscore, auc=curve["auc"], fpr=np.asarray(curve["fpr"]),
                   tpr=np.asarray(curve["tpr"]))
    return out


def generate(
    model: DGSM, labels: list[str] | None = None, samples: int = 0, seed: int | None = None
) -> dict[str, Any]:
    """MPE grid per class (the paper's prototypes) and, optionally, conditional samples."""
    labels = list(model.classes_) if labels is None else list(labels)
    out: dict[str, Any] = {"mpe": {c: model.generate(c) for c in labels}}
    if samples:
        out["samples"] = {
            c: model.sample(c, n=samples, seed=None if seed is None else seed + i)
            for i, c in enumerate(labels)
        }
    return out


def complete(
    model: DGSM,
    polar: Any,
    masks: Any | None = None,
    seed: int = 0,
    bins: int = 14,
    uncertainty: bool = True,
) -> dict[str, Any]:
    """MPE of masked cells given the rest, per-cell accuracy and per-cell uncertainty.

    ``masks`` (N, 21, 56) bool marks the cells to hide; ``None`` draws the paper's mask
    (a random 90-degree view: ``bins`` consecutive angle bins over all rings). Cells
    already -1 in ``polar`` are completed too but not scored. The uncertainty of a
    filled cell is 1 - its marginal posterior probability of the chosen state.
    """
    from ..baselines.completion import make_view_masks

    grids = check_polar(polar, allow_missing=True)
    if masks is None:
        masks = make_view_masks(grids.shape[0], seed=seed, bins=bins)
    masks = np.asarray(masks, dtype=bool)
    if masks.shape != grids.shape:
        raise ValueError(f"masks: expected shape {grids.shape}, got {masks.shape}")
    masked = grids.copy()
    masked[masks] = -1
    filled = model.complete(masked)
    scored = masks & (grids >= 0)
    out: dict[str, Any] = {"filled": filled, "masks": masks}
    if scored.any():
        out["accuracy"] = float(np.mean(filled[scored] == grids[scored]))
        out["per_sample_accuracy"] = np.array(
            [np.mean(f[m] == g[m]) if m.any() else np.nan for f, g, m in zip(filled, grids, scored)]
        )
    if uncertainty:
        marg = model.cell_marginals(masked)
        chosen = np.take_along_axis(marg, filled.astype(np.int64)[..., None], axis=-1)[..., 0]
        out["marginals"] = marg
        out["uncertainty"] = np.where(masked < 0, 1.0 - chosen, 0.0)
    return out
