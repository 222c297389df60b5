"""Local patterns: a mixture component's inner rings as mixtures over shared patches.

A bagged-mixture component (:mod:`spnkit_dgsm.mixture`) is a product of per-cell
factors. In the inner rings that over-counts: the rings next to the robot are 4-10 cm
wide, so dozens of cells see the same chair leg, and a product of per-cell factors
counts that one piece of evidence dozens of times, while the walls that carry a room's
size sit in the outer rings. With local patterns the inner rings are cut into polar
patches (:func:`ring_patches`: ring bands times sectors of 8 angle bins). A component holds,
per patch, a sum over ``J`` patterns (each a product of per-cell factors over the
patch's cells) with its own weights, and per-cell factors on the outer cells::

    component_k = prod_{outer v} sum_s theta_kvs [x_v=s]
                  * prod_g sum_j rho_kgj prod_{v in g} sum_s phi_(k)gjvs [x_v=s]

The patterns are each component's own (``scope="component"``, the ``DGSM()`` default)
or shared by the member's ``K`` components (``scope="member"``: ``phi_gjvs``, the
pattern products are shared children). A patch then costs a component one pattern
choice, not one factor per cell, and a pattern models the cells of a patch together.
On the development buildings, shared patterns (8 per patch) gained the most
classification but lost novelty AUC (0.04); each component's own 2 patterns kept the
AUC (-0.01) with most of the gain (see ``spnkit_dgsm.selection``). It is still one
valid SPN (the patches and the outer cells are disjoint), trained by the exact soft EM
of that network,
written with matrix products like :func:`spnkit_dgsm.mixture.em_step`
(``tests/dgsm/test_patterns.py`` checks one step against ``CompiledSPN.fit``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.special import logsumexp

from .factorised import component_log_likelihood, factorised_m_step, stopped
from .geometry import N_ANGLES, N_RINGS, N_STATES

__all__ = ["DEFAULT_BANDS", "SCOPES", "PatternParams", "check_patches", "fit_pattern_member",
           "pattern_em_step", "ring_patches"]

#: the inner ring bands of the default patches (rings [start, stop)): 0.30-0.65 m,
#: 0.65-0.97 m and 0.97-1.46 m from the robot
DEFAULT_BANDS: tuple[tuple[int, int], ...] = ((0, 6), (6, 9), (9, 12))
#: angle bins per patch (51.4 degrees). Note: 56 bins hold 7 such sectors, so the 180-degree
#: turn of the augmentation moves patch borders by half a sector; 7 bins (45 degrees, the
#: paper's view width) map sectors onto sectors, but measured on turned development frames
#: they classified 0.8 points worse (``spnkit_dgsm.selection``); with ``DGSM(invariant=True)``
#: the borders do not matter for turned frames
DEFAULT_SECTOR_BINS = 8


#: who owns a patch's patterns: the member (shared by its components) or each component
SCOPES = ("member", "component")


@dataclass
class PatternParams:
    """A member's local patterns: ``patches[g]`` cell indices of patch ``g``;
    ``log_phi[g]`` its patterns, (J, len(patches[g]), n_states) with ``scope="member"``
    (shared by the member's components) or (K, J, len(patches[g]), n_states) with
    ``scope="component"`` (each component its own); ``log_rho`` (K, G, J) each
    component's log weights over each patch's patterns."""

    patches: tuple[np.ndarray, ...]
    log_phi: tuple[np.ndarray, ...]
    log_rho: np.ndarray
    scope: str = "member"


def ring_patches(bands: Sequence[tuple[int, int]] = DEFAULT_BANDS,
                 sector_bins: int = DEFAULT_SECTOR_BINS) -> tuple[tuple[int, ...], ...]:
    """Polar patches: every ring band times every sector of ``sector_bins`` angle bins
    (cell ``r * N_ANGLES + j``)."""
    if N_ANGLES % sector_bins:
        raise ValueError(f"patch sectors: expected a divisor of {N_ANGLES} angle bins, "
                         f"got {sector_bins}")
    out = []
    for r0, r1 in bands:
        if not 0 <= r0 < r1 <= N_RINGS:
            raise ValueError(f"patch band: expected 0 <= start < stop <= {N_RINGS}, "
                             f"got {(r0, r1)}")
        for a0 in range(0, N_ANGLES, sector_bins):
            out.append(tuple(r * N_ANGLES + j for r in range(r0, r1)
                             for j in range(a0, a0 + sector_bins)))
    return tuple(out)


def check_patches(patches: Sequence[Sequence[int]], n_cells: int) -> tuple[np.ndarray, ...]:
    """The patches as index arrays; disjoint, non-empty, within ``n_cells``."""
    seen = np.zeros(n_cells, bool)
    out = []
    for g, p in enumerate(patches):
        idx = np.asarray(p, dtype=np.int64)
        if idx.ndim != 1 or len(idx) == 0:
            raise ValueError(f"patch {g}: expected a non-empty list of cells, got {p!r}")
        if idx.min() < 0 or idx.max() >= n_cells:
            raise ValueError(f"patch {g}: expected cells in [0, {n_cells}), got "
                             f"{idx.min()}..{idx.max()}")
        cells, counts = np.unique(idx, return_counts=True)
        twice = cells[(counts > 1) | seen[cells]]
        if len(twice):
            raise ValueError(f"patch {g}: cell {twice[0]} is in another patch or twice; "
                             "expected disjoint patches")
        seen[idx] = True
        out.append(idx)
    return tuple(out)


def _normalise(counts: np.ndarray) -> np.ndarray:
    return np.log(counts / counts.sum(axis=-1, keepdims=True))


class _Split:
    """One-hot rows cut into the outer cells and the patches (plus their missing masks)."""

    def __init__(self, X: np.ndarray, patches: tuple[np.ndarray, ...], n_states: int):
        n_cells = X.shape[1] // n_states
        X3 = X.reshape(len(X), n_cells, n_states)
        inner = np.zeros(n_cells, bool)
        for p in patches:
            inner[p] = True
        self.outer = np.flatnonzero(~inner)
        self.xo = np.ascontiguousarray(X3[:, self.outer].reshape(len(X), -1))
        self.xg = [np.ascontiguousarray(X3[:, p].reshape(len(X), -1)) for p in patches]
        miss = X3.sum(axis=-1) == 0
        self.mo = miss[:, self.outer].astype(np.float32) if miss.any() else None
        self.mg = [miss[:, p].astype(np.float32) for p in patches] if miss.any() else None


def _m_step(d: _Split, rk: np.ndarray, stats: list[tuple[np.ndarray, np.ndarray]],
            smoothing: float, n_states: int, scope: str, prev: tuple | None = None) -> tuple:
    """(log w (K,), log theta of the outer cells (K, n_outer, S), log phi per patch,
    log rho (K, G, J)) from the component responsibilities ``rk`` (N, K) and, per patch,
    (each row's responsibility for each pattern (N, J), or for each (component, pattern)
    pair (N, K * J) with ``scope="component"``; the pattern counts per component
    (K, J)); a missing cell counts its states in proportion to the previous parameters
    ``prev`` (the soft-EM expected counts)."""
    lw, log_theta = factorised_m_step(d.xo, rk, n_states, smoothing,
                                      None if prev is None else prev[1], d.mo)
    phis, rhos = [], []
    for g, (xg, (cols, rho_counts)) in enumerate(zip(d.xg, stats)):
        c = (cols.T @ xg).astype(np.float64).reshape(cols.shape[1], -1, n_states)
        if prev is not None and d.mg is not None:
            old = np.exp(prev[2][g]).reshape(c.shape)
            c += (cols.T @ d.mg[g]).astype(np.float64)[..., None] * old
        shape = rho_counts.shape + c.shape[1:] if scope == "component" else c.shape
        phis.append(_normalise(c + smoothing).reshape(shape))
        rhos.append(_normalise(rho_counts + smoothing))
    return lw, log_theta, tuple(phis), np.stack(rhos, axis=1)


def _member_patch(xg: np.ndarray, lphi: np.ndarray, lrho: np.ndarray):
    """Patterns shared by the components. With ``E[n, j] = exp(log P(x_g | pattern j) -
    max_j)`` (N, J) and the weights ``rho`` (K, J) in linear space, ``P(x_g | k) =
    exp(max) (E @ rho.T)``, and the expected counts follow from two more matrix
    products, so no (N, K, J) array is formed: pattern j of row n gets
    ``E[n, j] ((rk / S) @ rho)[n, j]``, and component k's count of pattern j is
    ``rho[k, j] ((rk / S).T @ E)[k, j]``, where ``S = E @ rho.T``. ``E`` is at most 1
    with a 1 in every row, so ``S`` >= the smallest pattern weight (> 0 by the
    smoothing): nothing underflows. Returns (log P(x_g | k) (N, K), stats(rk))."""
    lg = (xg @ lphi.reshape(len(lphi), -1).T.astype(np.float32)).astype(np.float64)
    top = lg.max(axis=1, keepdims=True)
    e = np.exp(lg - top)                                             # (N, J)
    rho = np.exp(lrho)                                               # (K, J)
    s = e @ rho.T                                                    # (N, K)

    def stats(rk):
        q = rk / s
        return (e * (q @ rho)).astype(np.float32), rho * (q.T @ e)
    return top + np.log(s), stats


@njit(cache=True, nogil=True, fastmath=True)
def _pattern_posterior(cl, lrho):  # pragma: no cover - compiled
    """log sum_j exp(cl[n, k * J + j] + lrho[k, j]) (N, K) and the posterior over j
    (N, K, J), in one pass with the max shift (``cl`` float32 (N, K * J); every value
    finite: the smoothing keeps every log weight and pattern factor > -inf)."""
    n = cl.shape[0]
    k, j = lrho.shape
    ll = np.empty((n, k))
    post = np.empty((n, k, j), np.float32)
    for r in range(n):
        for c in range(k):
            top = -np.inf
            for t in range(j):
                top = max(top, cl[r, c * j + t] + lrho[c, t])
            total = 0.0
            for t in range(j):
                v = np.exp(cl[r, c * j + t] + lrho[c, t] - top)
                post[r, c, t] = v
                total += v
            ll[r, c] = top + np.log(total)
            for t in range(j):
                post[r, c, t] /= total
    return ll, post


def _component_patch(xg: np.ndarray, lphi: np.ndarray, lrho: np.ndarray):
    """Each component's own patterns (lphi (K, J, n, S)): the (N, K, J) posterior of
    the pattern given the component. Returns (log P(x_g | k) (N, K), stats(rk))."""
    k, j = lrho.shape
    cl = xg @ lphi.reshape(k * j, -1).T.astype(np.float32)
    ll, post = _pattern_posterior(cl, lrho)

    def stats(rk):
        w = rk[:, :, None] * post                                    # (N, K, J)
        return w.reshape(len(xg), k * j), w.sum(axis=0, dtype=np.float64)
    return ll, stats


def _e_step(d: _Split, params: tuple, scope: str) -> tuple[np.ndarray, list, float]:
    """(component responsibilities (N, K), the M step's per-patch statistics, mean
    log-likelihood)."""
    lw, lto, lphi, lrho = params
    tot = component_log_likelihood(d.xo, lw, lto).astype(np.float64)
    patch = _component_patch if scope == "component" else _member_patch
    finish = []
    for g, xg in enumerate(d.xg):
        ll_g, stats = patch(xg, lphi[g], lrho[:, g, :])
        tot += ll_g
        finish.append(stats)
    ll = logsumexp(tot, axis=1)
    rk = np.exp(tot - ll[:, None])
    return rk.astype(np.float32), [f(rk) for f in finish], float(ll.mean())


def _random_stats(rk: np.ndarray, patterns: int, n_patches: int, scope: str,
                  rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """The M step's per-patch statistics of random (Dirichlet) pattern responsibilities
    given each component."""
    out = []
    for _ in range(n_patches):
        w = rk[:, :, None] * rng.dirichlet(np.ones(patterns), size=rk.shape).astype(np.float32)
        cols = w.reshape(len(w), -1) if scope == "component" else w.sum(axis=1)
        out.append((cols, w.sum(axis=0, dtype=np.float64)))
    return out


def pattern_em_step(X: np.ndarray, params: tuple, patches: tuple[np.ndarray, ...],
                    smoothing: float, n_states: int = N_STATES,
                    scope: str = "member") -> tuple[tuple, float]:
    """One soft-EM iteration from ``params`` = (log w, log theta outer, log phi per
    patch, log rho); returns (new params, mean log-likelihood before the step)."""
    d = _Split(X, patches, n_states)
    rk, stats, ll = _e_step(d, params, scope)
    return _m_step(d, rk, stats, smoothing, n_states, scope, params), ll


def fit_pattern_member(X: np.ndarray, components: int, patterns: int,
                       patches: tuple[np.ndarray, ...], smoothing: float, max_iter: int,
                       tol: float, rng: np.random.Generator, n_states: int = N_STATES,
                       scope: str = "member"):
    """Soft EM of one member with local patterns (owned by ``scope``: one of
    :data:`SCOPES`) from random (Dirichlet) responsibilities. Returns (log w, log theta
    (K, n_cells, S) with each patch cell's component marginal, PatternParams,
    history)."""
    if scope not in SCOPES:
        raise ValueError(f"pattern scope: expected one of {SCOPES}, got {scope!r}")
    d = _Split(X, patches, n_states)
    n = len(X)
    rk = rng.dirichlet(np.ones(components), size=n).astype(np.float32)
    params = _m_step(d, rk, _random_stats(rk, patterns, len(patches), scope, rng), smoothing,
                     n_states, scope)
    history: list[float] = []
    for _ in range(max_iter):
        rk, stats, ll = _e_step(d, params, scope)
        params = _m_step(d, rk, stats, smoothing, n_states, scope, params)
        history.append(ll)
        if stopped(history, tol):
            break
    lw, lto, lphi, lrho = params
    n_cells = X.shape[1] // n_states
    log_theta = np.empty((components, n_cells, n_states))
    log_theta[:, d.outer] = lto
    for g, p in enumerate(patches):  # a patch cell's marginal under each component
        phi = lphi[g] if scope == "component" else lphi[g][None]
        log_theta[:, p] = logsumexp(lrho[:, g, :, None, None] + phi, axis=1)
    return lw, log_theta, PatternParams(patches, lphi, lrho, scope), history
