"""How ``DGSM()``'s defaults were chosen: the development-building record the report shows.

Every row was measured on the development building only (simulator seed 1, aligned
floors, 4 leave-one-floor-out folds) with the report's own fold code
(``spnkit_dgsm.experiment.dgsm_fold``) and masks; ``python benchmarks/select_dgsm.py --variants
NAME,...`` reruns any of them. The evaluation building (seed 0) never entered a choice.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DevRow", "DEV_BASELINES", "DEV_SELECTION", "selection_table"]


@dataclass(frozen=True)
class DevRow:
    variant: str  #: ``benchmarks/select_dgsm.py`` variant name
    description: str
    classification: float  #: mean per-class recall, %, mean of the 4 folds
    auc: float  #: novelty AUC, mean of the 4 folds
    completion: float  #: masked-view completion accuracy, %, mean of the 4 folds
    decision: str


DEV_SELECTION: tuple[DevRow, ...] = (
    DevRow("dense", "the paper's dense random views, hard + soft EM, 180-degree turns",
           82.1, 0.721, 79.8, "replaced (the DGSM() of before)"),
    DevRow("mix12x6-nomirror", "bagged mixture, 6 members x 12 components, 180-degree turns",
           86.3, 0.806, 82.1, "improved on by mirror images"),
    DevRow("mix12x6", "the same plus mirror images", 87.2, 0.812, 82.6, "**default**"),
    DevRow("mix12x6-j1", "plus turns by one angle bin either way", 86.5, 0.810, 82.5,
           "did not pay (and doubles the fit time)"),
    DevRow("mix12x6-sub70", "random subspaces: components over 70 % of the cells", 87.7, 0.783,
           81.3, "not taken: +0.5 classification, -0.03 AUC, -1.3 completion"),
    DevRow("mix12x6-sub50", "random subspaces: components over 50 % of the cells", 87.5, 0.753,
           80.6, "not taken: density and completion lose more"),
)

#: the best baseline of each task on the same development folds
DEV_BASELINES = ("classification: MLP on the polar spectrum 85.2 %, SVM (test floor) 82.8 %; "
                 "completion: KNN 81.9 %; novelty: one-class SVM (test floor) AUC 0.33-0.76 "
                 "per fold")


def selection_table() -> list[list[str]]:
    """The record as table rows (header first), for the report."""
    rows = [["variant", "what", "class. %", "novelty AUC", "completion %", "decision"]]
    for r in DEV_SELECTION:
        rows.append([r.variant, r.description, f"{r.classification:.1f}", f"{r.auc:.3f}",
                     f"{r.completion:.1f}", r.decision])
    return rows
