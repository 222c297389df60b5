"""The bagged-mixture DGSM: per class, an ensemble of mixtures of factorised components.

The network over the cells and the class variable ``Y`` is one SPN::

    root = sum_c P(y=c) [Y=c] * ( sum_m sum_k (w_cmk / M) prod_v sum_s theta_cmkvs [x_v=s] )

i.e. per class a sum over ``M`` ensemble members (each trained on its own from its
own seed, then joined with weight ``1/M``: bagging by initialisation) of ``K``
products over all cells of per-cell categorical sums. The member and component sums
are written as one sum node per class (weights ``w_cmk / M``), which is the same
function as a sum over member sums.

Why this shape: on the development building (simulator seed 1, 4 leave-one-floor-out
folds) it was the best classifier, novelty detector and completer of every SPN we
tried, including the paper's dense random views (see the report's "how chosen"
column and the issue-11 note). A single mixture of ``M*K`` components trained jointly
is worse (the ensemble's gain is variance reduction across independently trained
members, which joint EM would undo).

With ``patterns > 0`` (the ``DGSM()`` default: 2, owned by each component), the inner
rings are cut into polar patches and each component holds, per patch, a sum over
patterns (its own, or shared by the member's components) instead of one factor per
cell (:mod:`spnkit_dgsm.patterns`).

Members are trained by :func:`fit_member`: soft EM written with dense matrix
products over the one-hot cells, the exact E and M steps of spnkit's soft EM on this
network shape (``tests/dgsm/test_mixture.py`` checks one step against
``CompiledSPN.fit(method="soft_em")`` on the assembled network); the matrix-product
form is ~100x faster than the general kernels on this wide, shallow shape.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp

import spnkit
from spnkit import Indicator, Product, Sum

from .factorised import (
    component_log_likelihood,
    factorised_m_step,
    missing_cells,
    one_hot,
    stopped,
)
from .geometry import N_CELLS, N_STATES
from .patterns import SCOPES, PatternParams, check_patches, fit_pattern_member

__all__ = ["MixtureOptions", "MemberParams", "build_mixture_network", "fit_member",
           "fit_mixture_ensemble", "em_step", "one_hot"]


@dataclass(frozen=True)
class MixtureOptions:
    """Knobs of the bagged mixture (defaults chosen on the development building)."""

    members: int = 6
    components: int = 12
    smoothing: float = 1.0
    max_iter: int = 50
    #: stop a member when its mean log-likelihood per grid moves less than this
    tol: float = 1e-3
    #: share of the cells a member's components model (drawn at random per member);
    #: the member models its other cells by one factorised distribution (random
    #: subspaces: 1.0 = every component over every cell)
    subspace: float = 1.0
    #: local patterns per patch (:mod:`spnkit_dgsm.patterns`); 0: per-cell factors on
    #: every cell
    patterns: int = 0
    #: the patches' cells (disjoint tuples of cell indices), for ``patterns > 0``
    patches: tuple[tuple[int, ...], ...] = ()
    #: who owns a patch's patterns: ``"member"`` (shared by its components) or
    #: ``"component"`` (each its own)
    pattern_scope: str = "member"

    def check(self) -> MixtureOptions:
        for name in ("members", "components", "max_iter"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"mixture {name}: expected an integer >= 1, got {v!r}")
        if not isinstance(self.patterns, (int, np.integer)) or self.patterns < 0:
            raise ValueError(f"mixture patterns: expected an integer >= 0, got "
                             f"{self.patterns!r}")
        if self.patterns and not self.patches:
            raise ValueError("mixture patterns: expected patches (tuples of cells) with "
                             f"patterns={self.patterns}, got none")
        if self.pattern_scope not in SCOPES:
            raise ValueError(f"mixture pattern_scope: expected one of {SCOPES}, got "
                             f"{self.pattern_scope!r}")
        if self.patterns and self.subspace < 1:
            raise ValueError("mixture patterns: expected subspace=1 with local patterns "
                             "(patterns=0, DGSM(mixture_patterns=0), for random subspaces), "
                             f"got subspace={self.subspace!r}")
        if not self.smoothing > 0:
            raise ValueError(f"mixture smoothing: expected a value > 0, got {self.smoothing!r}")
        if not 0 < self.subspace <= 1:
            raise ValueError(f"mixture subspace: expected a share in (0, 1], got "
                             f"{self.subspace!r}")
        return self


@dataclass
class MemberParams:
    """One member's parameters for one class: log component weights (K,) and log
    per-cell state probabilities (K, n_cells, n_states). ``cells``: boolean (n_cells,)
    mask of the cells the components model, or None for all; on the other cells every
    component holds the same distribution (the member's one factorised distribution)."""

    log_weights: np.ndarray
    log_theta: np.ndarray
    history: list[float]
    cells: np.ndarray | None = None
    #: local patterns of the inner patches (then ``log_theta`` holds, on a patch's
    #: cells, each component's marginal; the network uses the patterns)
    patterns: PatternParams | None = None


def em_step(X: np.ndarray, log_weights: np.ndarray, log_theta: np.ndarray,
            smoothing: float, missing: np.ndarray | None = None,
            ) -> tuple[np.ndarray, np.ndarray, float]:
    """One soft-EM iteration; returns (log weights, log theta, mean log-likelihood
    before the step). ``missing``: :func:`missing_cells` of ``X``."""
    ll = component_log_likelihood(X, log_weights, log_theta).astype(np.float64)
    tot = logsumexp(ll, axis=1)
    resp = np.exp(ll - tot[:, None]).astype(np.float32)
    lw, lt = factorised_m_step(X, resp, log_theta.shape[-1], smoothing, log_theta, missing)
    return lw, lt, float(tot.mean())


def _tie_cells(log_theta: np.ndarray, cells: np.ndarray | None,
               shared: np.ndarray | None) -> np.ndarray:
    """``log_theta`` with every component's distribution on the cells outside ``cells``
    replaced by ``shared`` (n_cells, n_states)."""
    if cells is None:
        return log_theta
    out = log_theta.copy()
    out[:, ~cells] = shared[~cells]
    return out


def fit_member(X: np.ndarray, opts: MixtureOptions, rng: np.random.Generator,
               n_states: int = N_STATES) -> MemberParams:
    """Soft EM of one K-component mixture from random (Dirichlet) responsibilities.

    With ``opts.subspace < 1`` the components model a random share of the cells and
    the other cells get one distribution shared by all components: the maximum-
    likelihood factorised fit (one component), which is also the EM fixed point of
    those cells' sums in the member's network (their flow is every row).
    """
    n_cells = X.shape[1] // n_states
    if opts.patterns:
        lw, lt, pats, history = fit_pattern_member(
            X, opts.components, opts.patterns, check_patches(opts.patches, n_cells),
            opts.smoothing, opts.max_iter, opts.tol, rng, n_states, opts.pattern_scope)
        return MemberParams(lw, lt, history, None, pats)
    cells = shared = None
    if opts.subspace < 1:
        cells = rng.random(n_cells) < opts.subspace
        ones = np.ones((X.shape[0], 1), np.float32)
        shared = factorised_m_step(X, ones, n_states, opts.smoothing)[1][0]
    resp = rng.dirichlet(np.ones(opts.components), size=X.shape[0]).astype(np.float32)
    lw, lt = factorised_m_step(X, resp, n_states, opts.smoothing)
    lt = _tie_cells(lt, cells, shared)
    missing = missing_cells(X, n_states)
    history: list[float] = []
    for _ in range(opts.max_iter):
        lw, lt, ll = em_step(X, lw, lt, opts.smoothing, missing)
        lt = _tie_cells(lt, cells, shared)
        history.append(ll)
        if stopped(history, opts.tol):
            break
    return MemberParams(lw, lt, history, cells)


def _cpus() -> int:
    """CPUs this process may run on (respects ``taskset``)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def fit_mixture_ensemble(grids: np.ndarray, y: np.ndarray, n_classes: int,
                         opts: MixtureOptions, seed: int,
                         progress: bool = False) -> list[list[MemberParams]]:
    """``members[c][m]``: every class's ensemble, each member from its own seed.

    The members are independent, so they are fitted on one thread per CPU (numpy's
    matrix products and the pattern kernel release the GIL; BLAS is held to one thread
    each meanwhile). Each member's random start comes from its own seed, so the result
    does not depend on the number of threads.
    """
    from concurrent.futures import ThreadPoolExecutor

    from threadpoolctl import threadpool_limits
    from tqdm.auto import tqdm

    opts.check()
    data = []
    for c in range(n_classes):
        rows = grids[y == c]
        if len(rows) == 0:
            raise ValueError(f"class {c}: no training grids")
        data.append(one_hot(rows))
    jobs = [(c, m) for c in range(n_classes) for m in range(opts.members)]

    def fit(job):
        c, m = job
        return fit_member(data[c], opts, np.random.default_rng([int(seed), c, m]))

    bar = tqdm(total=len(jobs), desc="mixture members", disable=not progress, leave=False)
    threads = min(_cpus(), len(jobs))
    with threadpool_limits(limits=1 if threads > 1 else None), \
            ThreadPoolExecutor(max_workers=threads) as pool:
        fitted = []
        for member in pool.map(fit, jobs):
            fitted.append(member)
            bar.update()
    bar.close()
    return [fitted[c * opts.members:(c + 1) * opts.members] for c in range(n_classes)]


def _components(mem: MemberParams, cells: Sequence[int], ind: list, order: list):
    """(component products over ``cells``, their weights); nodes appended to ``order``."""
    theta = np.exp(mem.log_theta)
    pats = mem.patterns
    if pats is not None:  # the patch cells come from the patterns (the member's or their own)
        inner = np.zeros(theta.shape[1], bool)
        for p in pats.patches:
            inner[p] = True
        cells = [v for v in cells if not inner[v]]
        own = pats.scope == "component"
        if not own:  # one set of pattern products per patch, children of every component
            shared = [_pattern_products(p, lphi, ind, order)
                      for p, lphi in zip(pats.patches, pats.log_phi)]
    comps = []
    for k in range(theta.shape[0]):
        sums = [Sum(ind[v], theta[k, v]) for v in cells]
        if pats is not None:
            prods = [_pattern_products(p, lphi[k], ind, order)
                     for p, lphi in zip(pats.patches, pats.log_phi)] if own else shared
            sums += [Sum(pr, np.exp(pats.log_rho[k, g])) for g, pr in enumerate(prods)]
        comps.append(Product(sums))
        order.extend(sums)
        order.append(comps[-1])
    return comps, np.exp(mem.log_weights)


def _pattern_products(patch: np.ndarray, log_phi: np.ndarray, ind: list, order: list):
    """One patch's pattern products (J of them), nodes appended to ``order``."""
    phi = np.exp(log_phi)
    prods = []
    for j in range(len(phi)):
        sums = [Sum(ind[v], phi[j, i]) for i, v in enumerate(patch)]
        prods.append(Product(sums))
        order.extend(sums)
        order.append(prods[-1])
    return prods


def _subspace_member(mem: MemberParams, ind: list, order: list) -> Product:
    """A random-subspace member: (mixture of its components over its cells) times
    the shared distribution of every other cell."""
    inside = np.flatnonzero(mem.cells)
    shared = [Sum(ind[v], np.exp(mem.log_theta[0, v])) for v in np.flatnonzero(~mem.cells)]
    order.extend(shared)
    factors = shared
    if len(inside):
        comps, w = _components(mem, inside, ind, order)
        factors = [Sum(comps, [float(x) for x in w])] + shared
        order.append(factors[0])
    member = Product(factors)
    order.append(member)
    return member


def build_mixture_network(members: Sequence[Sequence[MemberParams]], prior: np.ndarray,
                          n_cells: int = N_CELLS,
                          n_states: int = N_STATES) -> spnkit.CompiledSPN:
    """The one SPN of the ensemble (class variable ``n_cells``), compiled.

    Valid by construction (every product multiplies disjoint cells, every sum mixes
    nodes over the same scope), so the nodes go to the compiler in topological order
    without the generic validity check and sort (``spnkit.validate`` of a small
    instance is in the tests); that halves the build time on the 200k-node network.
    Members fitted with ``subspace < 1`` become one product each (their mixture over
    their cells times their shared cell sums), joined with weight ``1/M``.
    """
    n_classes = len(members)
    ind = [[Indicator(v, s, n_states) for s in range(n_states)] for v in range(n_cells)]
    order: list = [leaf for cell in ind for leaf in cell]
    class_nodes = []
    for c, ens in enumerate(members):
        children, weights = [], []
        for mem in ens:
            if mem.cells is None:  # components over every cell: flat into the class sum
                comps, w = _components(mem, range(n_cells), ind, order)
                children += comps
                weights += [float(x) / len(ens) for x in w]
            else:
                children.append(_subspace_member(mem, ind, order))
                weights.append(1.0 / len(ens))
        mix = Sum(children, weights, name=f"class_mixture:{c}")
        y_c = Indicator(n_cells, c, n_classes)
        class_nodes.append(Product([y_c, mix], name=f"class:{c}"))
        order.extend([mix, y_c, class_nodes[-1]])
    order.append(Sum(class_nodes, [float(p) for p in prior]))
    return spnkit.CompiledSPN.from_order(order)
