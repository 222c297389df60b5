"""Online use on a robot: feed laser scans with poses, get the place's class and novelty.

:class:`PlaceTracker` integrates each scan into a log-odds occupancy map
(:class:`spnkit_dgsm.data.OccupancyMapper`, known poses), cuts the robot-centred
polar grid of what is visible from the current position (walls occlude, 5 m), and
asks the trained DGSM for the class posterior and the novelty score log P(x) in a
single batched upward pass. ``complete()`` fills the unobserved part of the
current grid on request.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .data import OccupancyMapper, polar_from_map
from .data.grid import MAX_RADIUS
from .model import DGSM

__all__ = ["PlaceEstimate", "PlaceTracker"]


@dataclass
class PlaceEstimate:
    """What the tracker knows after one step."""

    polar: np.ndarray  # (21, 56) int8 local grid
    proba: np.ndarray  # (n_classes,) P(y | x)
    label: str  # argmax class
    log_likelihood: float  # log P(x): the novelty score
    is_novel: bool  # log P(x) below the threshold
    seconds: dict[str, float]


class PlaceTracker:
    """Streaming place classification and novelty detection from laser scans.

    Parameters
    ----------
    model: a fitted :class:`DGSM`.
    resolution, size, origin: the occupancy map (metres; ``origin`` is the world
        position of the map's lower-left corner).
    novelty_threshold: log P(x) below which a place is reported novel; ``None``
        takes the 5% quantile of the model's training log-likelihoods.
    """

    def __init__(
        self,
        model: DGSM,
        resolution: float = 0.05,
        size: tuple[float, float] = (60.0, 60.0),
        origin: tuple[float, float] = (-30.0, -30.0),
        novelty_threshold: float | None = None,
        max_range: float = 30.0,
    ) -> None:
        model._check_fitted()
        self.model = model
        self.mapper = OccupancyMapper(resolution, size, origin)
        self.max_range = float(max_range)
        if novelty_threshold is None:
            novelty_threshold = float(np.quantile(model.train_log_likelihood_, 0.05))
        self.novelty_threshold = float(novelty_threshold)
        self.last: PlaceEstimate | None = None

    def integrate(self, ranges: Any, angles: Any, pose: Any) -> None:
        """Add one scan (ranges in m, beam angles relative to the heading) at pose (x, y, theta)."""
        self.mapper.integrate(ranges, angles, pose, max_range=self.max_range)

    def local_grid(self, x: float, y: float) -> np.ndarray:
        """The (21, 56) polar grid visible from (x, y) in the current map."""
        window = self.mapper.window(x, y, MAX_RADIUS + 0.2)
        return polar_from_map(window, x=x, y=y)

    def estimate(self, x: float, y: float) -> PlaceEstimate:
        """Class posterior and novelty of the place at (x, y) given the map so far."""
        t0 = time.perf_counter()
        polar = self.local_grid(x, y)
        t1 = time.perf_counter()
        proba, log_px = self.model.classify_and_score(polar)
        t2 = time.perf_counter()
        est = PlaceEstimate(
            polar=polar,
            proba=proba[0],
            label=self.model.classes_[int(np.argmax(proba[0]))],
            log_likelihood=float(log_px[0]),
            is_novel=bool(log_px[0] < self.novelty_threshold),
            seconds={"grid": t1 - t0, "model": t2 - t1},
        )
        self.last = est
        return est

    def step(self, ranges: Any, angles: Any, pose: Any) -> PlaceEstimate:
        """Integrate a scan taken at ``pose`` and estimate the place there."""
        t0 = time.perf_counter()
        self.integrate(ranges, angles, pose)
        t_map = time.perf_counter() - t0
        est = self.estimate(float(pose[0]), float(pose[1]))
        est.seconds["map"] = t_map
        return est

    def complete(self, mask: Any | None = None) -> np.ndarray:
        """The last grid with the cells in ``mask`` (default: the unknown ones) filled by MPE."""
        if self.last is None:
            raise RuntimeError("no estimate yet: call step() or estimate() first")
        grid = self.last.polar.astype(np.int64)
        mask = grid == 0 if mask is None else np.asarray(mask, dtype=bool)
        return self.model.complete(np.where(mask, -1, grid))[0]
