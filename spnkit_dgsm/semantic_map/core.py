"""Label the places of a :class:`MapInput` with a trained DGSM.

One batched upward pass per chunk gives each place's class posterior and log P(x)
(:meth:`DGSM.classify_and_score`); a place is novel when log P(x) is below the
``novelty_quantile`` of the model's training log-likelihoods (as
:class:`spnkit_dgsm.PlaceTracker` does). Optionally the posterior is averaged over
the last ``smooth`` poses of a trajectory. For the viewer, the model completes each
place's grid with one of the model's angular views masked (MPE,
:meth:`DGSM.complete`), for every view of up to ``completions`` places.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..data.grid import N_ANGLES
from .inputs import MapInput

__all__ = ["MapOptions", "SemanticMap", "build_semantic_map", "smooth_posterior", "view_columns"]


@dataclass
class MapOptions:
    """Knobs of a semantic map."""

    #: average the posterior over the last k poses (1 = per pose, no smoothing)
    smooth: int = 1
    #: novel when log P(x) < this quantile of the training log-likelihoods (as PlaceTracker)
    novelty_quantile: float = 0.05
    #: precompute completions (every view) for at most this many places, evenly spread
    #: along the input; None = all places, 0 = none
    completions: int | None = 300
    #: angular views masked one at a time for the completions (56 bins / 8 = 7 bins each,
    #: the views of the DGSM network)
    views: int = 8
    #: grids per model call
    batch: int = 256
    progress: bool = True

    def check(self) -> None:
        if int(self.smooth) < 1:
            raise ValueError(f"smooth: expected a number of poses >= 1, got {self.smooth}")
        if not 0.0 <= self.novelty_quantile <= 1.0:
            raise ValueError(f"novelty_quantile: expected a value in [0, 1], got "
                             f"{self.novelty_quantile}")
        if self.completions is not None and self.completions < 0:
            raise ValueError(f"completions: expected >= 0 places (or None for all), got "
                             f"{self.completions}")
        if self.views < 1 or N_ANGLES % self.views:
            raise ValueError(f"views: expected a divisor of {N_ANGLES}, got {self.views}")


def view_columns(view: int, views: int = 8) -> slice:
    """Angle bins of view ``view`` (of ``views`` equal sectors, from -180 degrees on)."""
    w = N_ANGLES // views
    return slice(view * w, (view + 1) * w)


def smooth_posterior(proba: np.ndarray, k: int) -> np.ndarray:
    """Each row averaged with the k - 1 rows before it (fewer at the start)."""
    proba = np.asarray(proba, dtype=np.float64)
    if k <= 1:
        return proba.copy()
    c = np.cumsum(np.vstack([np.zeros((1, proba.shape[1])), proba]), axis=0)
    i = np.arange(1, len(proba) + 1)
    lo = np.maximum(i - k, 0)
    return (c[i] - c[lo]) / (i - lo)[:, None]


@dataclass
class SemanticMap:
    """A labelled floor: posteriors, novelty and completions of every place."""

    input: MapInput
    classes: list[str]
    proba: np.ndarray  # (N, C) per pose
    log_px: np.ndarray  # (N,)
    threshold: float
    train_log_likelihood: np.ndarray
    options: MapOptions
    smoothed: np.ndarray | None = None  # (N, C) when options.smooth > 1
    completion_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    #: (M, views, 21, bins) the masked view's cells as completed, for place completion_index[m]
    completion: np.ndarray = field(default_factory=lambda: np.zeros((0, 8, 21, 7), np.int8))

    @property
    def shown_proba(self) -> np.ndarray:
        """The posterior the map shows: smoothed if smoothing is on."""
        return self.proba if self.smoothed is None else self.smoothed

    @property
    def predicted(self) -> np.ndarray:
        return np.asarray(self.classes)[np.argmax(self.shown_proba, axis=1)]

    @property
    def confidence(self) -> np.ndarray:
        return self.shown_proba.max(axis=1)

    @property
    def novel(self) -> np.ndarray:
        return self.log_px < self.threshold

    def evaluation(self) -> dict[str, Any]:
        """Rates against the true labels (empty when the input has none).

        ``rate``: mean per-class recall (the report's classification rate) over the
        places whose true label is a model class, per pose and, with smoothing,
        smoothed; ``confusion``: counts, rows true, columns predicted (as shown);
        novelty: the share of known / novel-class places flagged novel.
        """
        from ..baselines.classify import classification_rate

        truth = self.input.label
        known = np.isin(truth, self.classes)
        out: dict[str, Any] = {"n_labelled": int((truth != "").sum()), "n_known": int(known.sum())}
        if known.any():
            per_pose = np.asarray(self.classes)[np.argmax(self.proba, axis=1)]
            rate, recalls, cm = classification_rate(truth[known], per_pose[known], self.classes)
            out.update(rate=rate, per_class_recall=recalls, accuracy=float(
                np.mean(per_pose[known] == truth[known])))
            if self.smoothed is not None:
                srate, srec, cm = classification_rate(truth[known], self.predicted[known],
                                                      self.classes)
                out.update(smoothed_rate=srate, smoothed_per_class_recall=srec,
                           smoothed_accuracy=float(np.mean(self.predicted[known] == truth[known])))
            out["confusion"] = np.asarray(cm).astype(int).tolist()
            out["known_flagged_novel"] = float(np.mean(self.novel[known]))
        novel_truth = (truth != "") & ~known
        out["n_novel_labelled"] = int(novel_truth.sum())
        if novel_truth.any():
            out["novel_flagged_novel"] = float(np.mean(self.novel[novel_truth]))
        return out


def _bar(total: int, desc: str, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="grid", disable=not enabled, leave=False)


def _completion_places(n: int, cap: int | None) -> np.ndarray:
    if cap is None or cap >= n:
        return np.arange(n)
    if cap == 0:
        return np.zeros(0, np.int64)
    return np.unique(np.linspace(0, n - 1, cap).round().astype(np.int64))


def complete_views(model, polar: np.ndarray, views: int, batch: int, bar=None) -> np.ndarray:
    """(M, views, 21, bins): for each grid and view, that view's cells as the model fills
    them with the view masked (-1) and the rest observed."""
    m = len(polar)
    w = N_ANGLES // views
    out = np.zeros((m, views, polar.shape[1], w), dtype=np.int8)
    jobs = [(i, v) for i in range(m) for v in range(views)]
    for lo in range(0, len(jobs), batch):
        chunk = jobs[lo:lo + batch]
        grids = np.stack([polar[i] for i, _ in chunk]).astype(np.int64)
        for k, (_, v) in enumerate(chunk):
            grids[k][:, view_columns(v, views)] = -1
        filled = model.complete(grids)
        for k, (i, v) in enumerate(chunk):
            out[i, v] = filled[k][:, view_columns(v, views)]
        if bar is not None:
            bar.update(len(chunk))
    return out


def build_semantic_map(model, inp: MapInput, options: MapOptions | None = None) -> SemanticMap:
    """Classify, score and (for the viewer) complete every place of ``inp``."""
    opts = options or MapOptions()
    opts.check()
    if getattr(model, "train_log_likelihood_", None) is None:
        raise ValueError(f"expected a fitted DGSM (fit it or load a model file), got "
                         f"{type(model).__name__} without training log-likelihoods")
    train_ll = np.asarray(model.train_log_likelihood_, dtype=np.float64)
    if train_ll.size == 0:
        raise ValueError("the model file has no training log-likelihoods, so there is no novelty "
                         "threshold; retrain it with 'spnkit-dgsm train'")
    n = len(inp.x)
    idx = _completion_places(n, opts.completions)
    bar = _bar(n + len(idx) * opts.views, f"labelling {inp.name}", opts.progress)
    proba, log_px = [], []
    for lo in range(0, n, opts.batch):
        p, s = model.classify_and_score(inp.polar[lo:lo + opts.batch])
        proba.append(p)
        log_px.append(s)
        bar.update(min(opts.batch, n - lo))
    proba_a, log_a = np.concatenate(proba), np.concatenate(log_px)
    bar.set_description(f"completing views of {len(idx)} places")
    completion = complete_views(model, inp.polar[idx], opts.views, opts.batch, bar)
    bar.close()
    return SemanticMap(
        input=inp, classes=list(model.classes_), proba=proba_a, log_px=log_a,
        threshold=float(np.quantile(train_ll, opts.novelty_quantile)),
        train_log_likelihood=train_ll, options=opts,
        smoothed=smooth_posterior(proba_a, int(opts.smooth)) if opts.smooth > 1 else None,
        completion_index=idx, completion=completion,
    )
