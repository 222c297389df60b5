"""The augmentation's symmetry group, for an exactly invariant DGSM.

A polar grid turns by ``360 / 56`` degrees when its angle bins shift cyclically by
one, and mirrors (angle -> -angle) when they are reversed (bin ``j -> 55 - j``). The
training augmentation (``augment_shifts``, ``augment_mirror``) adds such copies of
every grid. When those copies form a group ``G`` (the shifts with 0 are closed under
addition mod 56; the default ``(28,)`` with mirror images is the 4 elements
{identity, 180-degree turn, mirror, turn + mirror}), the model

    P_G(x, y) = 1/|G| sum_{g in G} P(g x, y)

is a sum over |G| copies of the trained network with their leaves moved by ``g`` and
the weights tied: still one valid SPN (:mod:`spnkit_dgsm.rotation` builds such copies
explicitly), and exactly invariant, ``P_G(h x, y) = P_G(x, y)`` for ``h`` in ``G``.
The DGSM evaluates it by querying the one network on the |G| moved grids.

Training with :func:`canonical_augment` orders every grid's copies canonically, so
the training rows do not depend on which copy of a grid was observed: a floor mapped
in a frame turned by an element of ``G`` gives the same fit, bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .geometry import N_ANGLES

__all__ = ["Transform", "apply", "canonical_augment", "group", "invert"]

#: (shift in angle bins, mirrored after the shift)
Transform = tuple[int, bool]


def group(shifts: Sequence[int], mirror: bool) -> tuple[Transform, ...]:
    """The transforms of the augmentation (identity first), checked to form a group."""
    subgroup = sorted({0} | {int(k) % N_ANGLES for k in shifts})
    closed = {(a + b) % N_ANGLES for a in subgroup for b in subgroup}
    if not closed <= set(subgroup):
        raise ValueError(
            f"invariant=True: expected augment_shifts that form a group with 0 under "
            f"addition mod {N_ANGLES} (e.g. (28,) or (14, 28, 42)), got {tuple(shifts)}; "
            "or pass invariant=False")
    return tuple((k, m) for m in ((False, True) if mirror else (False,)) for k in subgroup)


def apply(grids: np.ndarray, t: Transform) -> np.ndarray:
    """``grids`` (N, rings, angles) turned by ``t[0]`` bins, then mirrored if ``t[1]``."""
    out = np.roll(grids, t[0], axis=-1) if t[0] else grids
    return out[..., ::-1] if t[1] else out


def invert(grids: np.ndarray, t: Transform) -> np.ndarray:
    """The inverse of :func:`apply` (``invert(apply(x, t), t) == x``)."""
    out = grids[..., ::-1] if t[1] else grids
    return np.roll(out, -t[0], axis=-1) if t[0] else out


def canonical_augment(grids: np.ndarray, y: np.ndarray,
                      transforms: Sequence[Transform]) -> tuple[np.ndarray, np.ndarray]:
    """Every grid's orbit ``{g x : g in transforms}``, ``len(transforms)`` blocks of
    ``len(grids)`` rows; row ``i`` of block ``b`` is the ``b``-th copy of grid ``i`` in
    byte order, so the rows are the same whichever copy of a grid was given."""
    copies = np.stack([apply(grids, t) for t in transforms], axis=1)  # (N, G, R, A)
    flat = copies.reshape(len(grids), len(transforms), -1)
    out = np.empty_like(copies)
    for i in range(len(grids)):
        order = sorted(range(len(transforms)), key=lambda b: flat[i, b].tobytes())
        out[i] = copies[i, order]
    return np.concatenate(list(out.swapaxes(0, 1))), np.concatenate([y] * len(transforms))
