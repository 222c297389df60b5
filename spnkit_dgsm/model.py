"""The DGSM estimator: one SPN over a place's class and its polar occupancy grid.

``DGSM`` follows scikit-learn conventions (``fit``, ``predict``, ``predict_proba``,
``score_samples``, ``get_params``/``set_params``) and adds the generative queries of
the paper: ``complete`` (missing cells by per-cell max-marginals, MPE or approximate
marginal MAP) and ``generate`` (MPE grid of a class). The default network is the
bagged mixture of :mod:`spnkit_dgsm.mixture` (per class an ensemble of mixtures of
components, per-cell factors on the outer rings and local patterns on the inner ones,
:mod:`spnkit_dgsm.patterns`; soft EM); ``architecture="dense"`` builds the paper's network
from the DSL config shipped in ``spnkit_dgsm/configs/dgsm.toml`` (or any config a user
passes), trained with hard EM. Either is trained exactly once; every query reuses that
one model.

Grids are (N, 21, 56) integer arrays, rings first, as produced by
:mod:`spnkit_dgsm.data`: 0 unknown, 1 empty, 2 occupied, and -1 for a *missing*
(masked) cell that is marginalised. Unknown is an observed value, not missing.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from ._checks import check_completion, check_loaded
from .geometry import N_ANGLES, N_CELLS, N_RINGS, N_STATES
from .patterns import DEFAULT_SECTOR_BINS
from .structure import build_dgsm_network, set_class_prior
from .symmetry import Transform, apply, canonical_augment, group, invert

__all__ = ["DGSM", "check_polar", "em_iteration_cap"]

#: parameters whose default changed after model files existed: a file without them was
#: trained (and answers) with these values
PARAMS_BEFORE_FILES_HAD_THEM = {"invariant": False}

#: the network shapes of ``DGSM(architecture=...)``
ARCHITECTURES = ("mixture", "dense")

#: structure overrides of the "dense" architecture (the DSL config's views and class blocks)
DENSE_STRUCTURE = ("views", "view_mixtures", "view_top_sums", "class_decompositions",
                   "class_subsets", "class_mixtures")

#: completion method -> upward pass of the MPE query
COMPLETION_UPWARD = {"max": "max", "mpe": "max", "sum": "sum", "marginal_map": "sum"}


def check_polar(polar: Any, *, allow_missing: bool, name: str = "polar") -> np.ndarray:
    """Validate grids and return them as an (N, 21, 56) int64 array.

    Accepts a single grid (21, 56) too (returned with a leading axis of 1).
    """
    arr = np.asarray(polar)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (N_RINGS, N_ANGLES):
        raise ValueError(
            f"{name}: expected an array of shape (N, {N_RINGS}, {N_ANGLES}) "
            f"(rings first), got shape {np.shape(polar)}"
        )
    if arr.shape[0] == 0:
        raise ValueError(f"{name}: expected at least one grid, got none")
    if not np.issubdtype(arr.dtype, np.integer):
        if np.issubdtype(arr.dtype, np.floating) and np.all(np.isfinite(arr)) and np.all(
            arr == np.round(arr)
        ):
            arr = arr.astype(np.int64)
        else:
            raise ValueError(
                f"{name}: expected integer cell states (0 unknown, 1 empty, 2 occupied"
                f"{', -1 missing' if allow_missing else ''}), got dtype {arr.dtype}"
            )
    lo = -1 if allow_missing else 0
    bad = (arr < lo) | (arr > N_STATES - 1)
    if bad.any():
        i, r, a = (int(v) for v in np.argwhere(bad)[0])
        allowed = "-1 (missing), 0, 1, 2" if allow_missing else "0, 1, 2"
        raise ValueError(
            f"{name}[{i}, {r}, {a}]: expected a cell state in {{{allowed}}}, got {arr[i, r, a]}"
        )
    return arr.astype(np.int64, copy=False)


class DGSM(ClassifierMixin, BaseEstimator):
    """Deep Generative Spatial Model (Pronobis & Rao), a scikit-learn estimator.

    Parameters
    ----------
    architecture:
        ``None`` (default): ``"dense"`` when ``config``, a view/class structure override or
        ``shared_views=True`` is given (the options of that architecture, as before this
        parameter existed), else ``"mixture"``; the choice is ``architecture_`` after fit.
        ``"mixture"``: per class, an ensemble of ``members`` mixtures of
        ``components`` factorised components over all cells, each member trained on its
        own (soft EM from its own seed) and all joined in one SPN
        (:mod:`spnkit_dgsm.mixture`). Chosen on the development building (simulator
        seed 1), where it beat the dense random views on classification, novelty and
        completion (see the report). ``"dense"``: the paper's network from the DSL
        ``config`` (random dense view SPNs, hard EM); ``DGSM.paper()`` uses it.
    members, components, mixture_smoothing, mixture_iter:
        The ``"mixture"`` architecture: ensemble size per class, components per member,
        Dirichlet pseudo-count of every sum in the M step, and at most this many soft-EM
        iterations per member (each stops when its mean log-likelihood moves < 1e-3).
    mixture_subspace:
        The ``"mixture"`` architecture: share of the cells each member's components
        model, drawn at random per member (random subspaces); the member models its
        other cells by one factorised distribution. ``1.0``: every cell.
    mixture_patterns, mixture_pattern_scope:
        The ``"mixture"`` architecture: local patterns per inner patch
        (:mod:`spnkit_dgsm.patterns`): the inner rings (to 1.46 m) are cut into 21 polar
        patches (3 ring bands x sectors of 8 angle bins), and a component holds, per patch, a
        sum over this many patterns instead of one factor per cell; the patterns belong
        to each component (``"component"``, the default) or are shared by a member's
        components (``"member"``). ``mixture_patterns=0``: per-cell factors on every cell.
    mixture_sector_bins:
        Angle bins per patch sector (a divisor of 56).
    config:
        ``architecture="dense"`` only. Path to a DSL config (TOML/YAML) or a config
        dict; ``None`` uses the packaged ``dgsm.toml`` (8 views; per view dense: 1
        decomposition, 2 subsets, 4 mixtures, 14 top sums; per class over views: 4
        decompositions, 4 subsets, 5 mixtures).
    views, view_mixtures, view_top_sums, class_decompositions, class_subsets,
    class_mixtures:
        ``architecture="dense"``: structure overrides (``None`` keeps the config's value).
    shared_views:
        ``architecture="dense"``. ``False`` (default): every class has its own view
        sub-networks, so each class sub-network is trained on its class's samples only
        (as the authors' code did);
        ``True``: the 8 view sub-networks are shared by all classes (smaller network).
    seed:
        Seeds structure generation and weight initialisation.
    max_iter, tol:
        ``architecture="dense"``. Hard-EM stopping: at most ``max_iter`` iterations
        (paper: 300), stop when the mean training log-likelihood changes by less than
        ``tol`` (authors: 0.05).
    smoothing, smoothing_decay, initial_count, accumulate_counts, upward, weighted, init:
        ``architecture="dense"``. Hard-EM options passed to
        :meth:`spnkit.CompiledSPN.fit` (``upward="sum"``: sums upward, max downward,
        which the paper found best; ``weighted=False``: the downward pass picks the
        child with the largest value, ignoring the weight, which avoids every sample
        collapsing onto one product per class). The
        defaults were chosen on a separate development building (simulator seed 1),
        never on the evaluation floors; see the report.
    refine_iter:
        ``architecture="dense"``. At most this many soft-EM iterations after hard EM
        (0 = hard EM only, as in the paper); they stop when the mean log-likelihood
        changes by less than 1e-6. Soft EM climbs the exact likelihood from the hard-EM
        solution.
    class_prior:
        ``"train"``: the root weights are the class shares of the training set;
        ``"uniform"``: equal priors.
    objective:
        ``"generative"``: EM only (hard EM, then soft-EM refinement; the behaviour
        before hybrid training existed); ``"hybrid"``: after EM, Adam on the weights'
        log-space softmax parameters ascends the class-balanced mean of
        ``log P(x, y) + discriminative_weight * log P(y | x)``, stopped early on
        held-out training places (see ``validation_fraction``).
    discriminative_weight:
        ``lambda`` of the hybrid objective (0: generative gradient on log P(x, y)).
    hybrid_epochs, learning_rate, batch_size, patience:
        Adam settings of the hybrid stage: at most ``hybrid_epochs`` passes over the
        training rows, stop after ``patience`` epochs without a better validation
        objective and keep the best weights.
    validation_fraction:
        Share of the training places held out for early stopping: whole groups when
        ``fit(..., groups=floors)`` is given (at least one group), else contiguous runs
        of consecutive places (neighbouring places are nearly identical, so a random
        split would not measure generalisation).
    early_stopping:
        Validation score of the hybrid stage: ``"conditional"``, the class-balanced mean
        log P(y | x) of the held-out places; ``"objective"``, the hybrid objective.
    augment_shifts:
        Cyclic shifts (in angle bins) of every training grid added to the training set
        (rotation augmentation). Default ``(28,)``: a 180-degree copy of every grid,
        chosen on the development building (classification +3.5 / +2.1 points on two
        dev folds, see the report); ``()`` (no augmentation) is the old behaviour.
    augment_mirror:
        Also add the mirror image of every training grid (and of its shifted copies):
        the angle axis reversed, a reflection of the place about the map's x axis
        (with the 180-degree shift it gives the reflection about the y axis too).
        Default ``True``, chosen on the development building: with the mixture
        architecture it raised classification on every dev fold (see the report and
        ``benchmarks/select_dgsm.py``). ``False`` is the behaviour before this option.
    completion:
        Default of :meth:`complete`: ``"max"`` (or ``"mpe"``): max-product MPE over the
        missing cells and the class jointly, as in the paper; ``"sum"`` (or
        ``"marginal_map"``): sums upward, max downward, an approximation of the
        marginal MAP of the missing cells (class and latent sums summed out);
        ``"marginals"`` (default, chosen on the development building: 80.6 / 78.1 % of
        masked cells right on two dev folds vs 79.0 / 76.9 % for MPE and 78.6 / 75.1 %
        for the marginal-MAP approximation): each missing cell set to the argmax of its
        own posterior (per-cell max-marginals; maximises the expected number of correct
        cells). ``"max"`` is the behaviour before this option.
    invariant:
        Exactly invariant to the augmentation's turns and mirror images
        (:mod:`spnkit_dgsm.symmetry`): every query answers for ``1/|G| sum_g P(g x, y)``
        over the group ``G`` of the augmentation (one valid SPN: tied copies of the
        network), and training orders each grid's copies canonically, so a floor mapped
        in a turned or mirrored frame gives the same model and the same answers. Needs
        ``augment_shifts`` that form a group with 0 (the default ``(28,)`` does).
        Queries cost ``|G|`` (4 by default) passes instead of one. Default ``True``,
        chosen on the development buildings (5 buildings, 20 folds, against ``False``:
        classification within noise, novelty AUC and completion slightly higher, and a
        turned floor gives the same model); ``False`` is the behaviour before this option.
    verbose:
        Progress bar and per-iteration log during training.
    """

    def __init__(
        self,
        config: str | Path | dict | None = None,
        *,
        architecture: str | None = None,
        members: int = 6,
        components: int = 12,
        mixture_smoothing: float = 1.0,
        mixture_iter: int = 50,
        mixture_subspace: float = 1.0,
        mixture_patterns: int = 2,
        mixture_pattern_scope: str = "component",
        mixture_sector_bins: int = DEFAULT_SECTOR_BINS,
        views: int | None = None,
        view_mixtures: int | None = None,
        view_top_sums: int | None = None,
        class_decompositions: int | None = None,
        class_subsets: int | None = None,
        class_mixtures: int | None = None,
        shared_views: bool = False,
        seed: int = 0,
        max_iter: int = 300,
        tol: float = 0.05,
        smoothing: float = 0.1,
        smoothing_decay: float = 0.0,
        initial_count: float = 1.0,
        accumulate_counts: bool = True,
        upward: str = "sum",
        weighted: bool = False,
        init: str = "random",
        refine_iter: int = 5,
        class_prior: str = "train",
        completion: str = "marginals",
        objective: str = "generative",
        discriminative_weight: float = 1.0,
        hybrid_epochs: int = 30,
        learning_rate: float = 0.05,
        batch_size: int = 128,
        patience: int = 3,
        validation_fraction: float = 0.25,
        early_stopping: str = "conditional",
        augment_shifts: Sequence[int] = (28,),
        augment_mirror: bool = True,
        invariant: bool = True,
        verbose: bool = False,
    ) -> None:
        self.config = config
        self.architecture = architecture
        self.members = members
        self.components = components
        self.mixture_smoothing = mixture_smoothing
        self.mixture_iter = mixture_iter
        self.mixture_subspace = mixture_subspace
        self.mixture_patterns = mixture_patterns
        self.mixture_pattern_scope = mixture_pattern_scope
        self.mixture_sector_bins = mixture_sector_bins
        self.views = views
        self.view_mixtures = view_mixtures
        self.view_top_sums = view_top_sums
        self.class_decompositions = class_decompositions
        self.class_subsets = class_subsets
        self.class_mixtures = class_mixtures
        self.shared_views = shared_views
        self.seed = seed
        self.max_iter = max_iter
        self.tol = tol
        self.smoothing = smoothing
        self.smoothing_decay = smoothing_decay
        self.initial_count = initial_count
        self.accumulate_counts = accumulate_counts
        self.upward = upward
        self.weighted = weighted
        self.init = init
        self.refine_iter = refine_iter
        self.class_prior = class_prior
        self.completion = check_completion(completion)
        self.objective = objective
        self.discriminative_weight = discriminative_weight
        self.hybrid_epochs = hybrid_epochs
        self.learning_rate = learning_rate
        self.batch_size = batch_size
        self.patience = patience
        self.validation_fraction = validation_fraction
        self.early_stopping = early_stopping
        self.augment_shifts = augment_shifts
        self.augment_mirror = augment_mirror
        self.invariant = invariant
        self.verbose = verbose

    # ------------------------------------------------------------------ params
    @classmethod
    def _param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return [p for p in sig.parameters if p != "self"]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Constructor parameters (scikit-learn convention)."""
        return {k: getattr(self, k) for k in self._param_names()}

    def set_params(self, **params: Any) -> DGSM:
        """Set constructor parameters; unknown names raise ValueError."""
        valid = set(self._param_names())
        for k, v in params.items():
            if k not in valid:
                raise ValueError(f"DGSM.set_params: unknown parameter {k!r}; valid: {sorted(valid)}")
            setattr(self, k, v)
        return self

    def __repr__(self, N_CHAR_MAX: int = 700) -> str:
        defaults = {
            k: p.default for k, p in inspect.signature(type(self).__init__).parameters.items()
        }
        shown = [f"{k}={v!r}" for k, v in self.get_params().items() if defaults.get(k) != v]
        return f"DGSM({', '.join(shown)})"

    # ----------------------------------------------------------------- helpers
    def _check_fitted(self) -> None:
        if not hasattr(self, "network_"):
            raise RuntimeError("this DGSM is not fitted yet: call fit(polar, labels) first")

    def _structure_overrides(self) -> dict[str, Any]:
        out = {k: getattr(self, k) for k in DENSE_STRUCTURE if getattr(self, k) is not None}
        if not self.shared_views:
            out["blocks[views].per_class"] = True
        return out

    def _rows(self, polar: np.ndarray, y: np.ndarray | None = None) -> np.ndarray:
        """Flatten grids to network rows: cells ring-major then the class variable."""
        n = polar.shape[0]
        X = np.empty((n, N_CELLS + 1), dtype=np.float64)
        X[:, :N_CELLS] = polar.reshape(n, N_CELLS)
        X[:, N_CELLS] = -1 if y is None else y
        return X

    def _class_index(self, label: Any) -> int:
        try:
            return self.classes_.index(str(label))
        except ValueError:
            raise ValueError(
                f"unknown class {label!r}: this model knows {list(self.classes_)}"
            ) from None

    # --------------------------------------------------------------- training
    def fit(self, polar: Any, labels: Sequence[str], groups: Any = None) -> DGSM:
        """Build the network and train it once on labelled grids.

        EM (hard, then soft refinement); with ``objective="hybrid"`` then the hybrid
        gradient stage, early-stopped on held-out places (``groups``, e.g. the floor
        of every place, makes the held-out part whole groups).
        """
        from .data import KNOWN_CLASSES

        if self.class_prior not in ("train", "uniform"):
            raise ValueError(
                f"class_prior: expected 'train' or 'uniform', got {self.class_prior!r}"
            )
        check_completion(self.completion)
        if self.objective not in ("generative", "hybrid"):
            raise ValueError(
                f"objective: expected 'generative' or 'hybrid', got {self.objective!r}"
            )
        grids = check_polar(polar, allow_missing=True)
        labels = np.asarray(labels).astype(str)
        if labels.shape != (grids.shape[0],):
            raise ValueError(
                f"labels: expected {grids.shape[0]} labels (one per grid), got shape {labels.shape}"
            )
        if groups is not None:
            groups = np.asarray(groups)
            if groups.shape != (grids.shape[0],):
                raise ValueError(f"groups: expected {grids.shape[0]} values (one per grid), "
                                 f"got shape {groups.shape}")
        present = set(labels.tolist())
        if len(present) < 2:
            raise ValueError(f"labels: expected at least 2 classes, got {sorted(present)}")
        if present <= set(KNOWN_CLASSES):
            classes = [c for c in KNOWN_CLASSES if c in present]
        else:
            classes = sorted(present)
        self.classes_ = classes
        y = np.array([classes.index(s) for s in labels], dtype=np.float64)

        self.architecture_ = self._resolve_architecture()
        val = _validation_rows(len(y), self.validation_fraction, groups, self.seed)
        if self.objective == "generative":
            val = np.zeros(len(y), dtype=bool)
        grids_all, y_all = grids, y
        # the held-out rows of the hybrid stage's early stopping stay out of EM too
        if self.invariant:
            grids, y = canonical_augment(grids[~val], y[~val], self._group())
        else:
            grids, y = _augment(grids[~val], y[~val], self.augment_shifts,
                                self.augment_mirror)
        prior = self._prior(y_all, len(classes))
        t0 = time.perf_counter()
        if self.architecture_ == "mixture":
            net = self._fit_mixture(grids, y, len(classes), prior)
        else:
            net = self._fit_dense(grids, y, classes)
        self.hybrid_history_ = []
        t1 = time.perf_counter()
        if self.objective == "hybrid":
            self.hybrid_history_ = self._fit_hybrid(net, grids_all, y_all, val)
        self.train_info_ = {"n_hard_iter": self.n_hard_iter_,
                            "n_em_iter": len(self.history_) - 1,
                            "em_seconds": t1 - t0, "hybrid_seconds": time.perf_counter() - t1,
                            "n_epochs": max(len(self.hybrid_history_) - 1, 0)}
        self.class_prior_ = prior
        set_class_prior(net, prior)
        self.network_ = net
        self.n_train_ = int(grids_all.shape[0])
        train_ll = self.score_samples(grids_all)
        self.train_log_likelihood_ = train_ll
        return self

    def _resolve_architecture(self) -> str:
        if self.architecture is None:
            dense_only = self.config is not None or self.shared_views or any(
                getattr(self, k) is not None for k in DENSE_STRUCTURE)
            return "dense" if dense_only else "mixture"
        if self.architecture not in ARCHITECTURES:
            raise ValueError(f"architecture: expected one of {list(ARCHITECTURES)} or None, "
                             f"got {self.architecture!r}")
        return self.architecture

    def _prior(self, y: np.ndarray, n_classes: int) -> np.ndarray:
        if self.class_prior == "uniform":
            return np.full(n_classes, 1.0 / n_classes)
        counts = np.bincount(y.astype(np.int64), minlength=n_classes).astype(np.float64)
        return counts / counts.sum()

    def _fit_mixture(self, grids: np.ndarray, y: np.ndarray, n_classes: int,
                     prior: np.ndarray) -> Any:
        """The bagged-mixture network (:mod:`spnkit_dgsm.mixture`), trained."""
        from .mixture import MixtureOptions, build_mixture_network, fit_mixture_ensemble
        from .patterns import ring_patches

        opts = MixtureOptions(members=self.members, components=self.components,
                              smoothing=self.mixture_smoothing, max_iter=self.mixture_iter,
                              subspace=self.mixture_subspace, patterns=self.mixture_patterns,
                              patches=(ring_patches(sector_bins=self.mixture_sector_bins)
                                       if self.mixture_patterns else ()),
                              pattern_scope=self.mixture_pattern_scope)
        members = fit_mixture_ensemble(grids, y.astype(np.int64), n_classes, opts,
                                       seed=self.seed, progress=self.verbose)
        self.class_var_ = N_CELLS
        # history: the ensemble's mean training log-likelihood per soft-EM iteration
        n_it = max(len(m.history) for ens in members for m in ens)
        hist = np.array([[m.history[min(i, len(m.history) - 1)] for i in range(n_it)]
                         for ens in members for m in ens])
        self.history_ = [float(v) for v in hist.mean(axis=0)]
        self.n_hard_iter_ = 0
        return build_mixture_network(members, prior)

    def _fit_dense(self, grids: np.ndarray, y: np.ndarray, classes: list[str]) -> Any:
        """The paper's network from the DSL config, trained with hard then soft EM."""
        built = build_dgsm_network(
            n_classes=len(classes),
            class_names=classes,
            config=self.config,
            seed=self.seed,
            overrides=self._structure_overrides(),
        )
        self.class_var_ = built.class_var
        net = built.network
        X = self._rows(grids, y)
        self.history_ = net.fit(
            X,
            method="hard_em",
            max_iter=self.max_iter,
            tol=self.tol,
            smoothing=self.smoothing,
            smoothing_decay=self.smoothing_decay,
            initial_count=self.initial_count,
            accumulate=self.accumulate_counts,
            upward=self.upward,
            weighted=self.weighted,
            init=self.init,
            seed=self.seed,
            verbose=self.verbose,
        )
        self.n_hard_iter_ = len(self.history_) - 1
        if self.refine_iter > 0:
            # stops early once the likelihood stops moving (on the dev building it still
            # climbs ~1 nat per grid per pass after 25 passes: more passes give a better
            # density and completion but not a better classifier, see the report)
            refined = net.fit(X, method="soft_em", max_iter=self.refine_iter, tol=1e-6,
                              smoothing=min(self.smoothing, 0.01), verbose=self.verbose)
            self.history_ = list(self.history_) + list(refined)[1:]
        return net

    def _fit_hybrid(self, net: Any, grids: np.ndarray, y: np.ndarray,
                    val: np.ndarray) -> list[float]:
        from spnkit.learn.gradient import fit_hybrid, hybrid_objective

        tr_grids, tr_y = _augment(grids[~val], y[~val], self.augment_shifts, self.augment_mirror)
        X_val = self._rows(grids[val], y[val]) if val.any() else None

        def val_score(n: Any) -> float:  # class-balanced held-out mean log P(y | x)
            return hybrid_objective(n, X_val, self.class_var_, 1.0, generative=False)

        return fit_hybrid(
            net, self._rows(tr_grids, tr_y), self.class_var_, lam=float(self.discriminative_weight),
            X_val=X_val, max_epochs=int(self.hybrid_epochs), patience=int(self.patience),
            learning_rate=float(self.learning_rate), batch_size=int(self.batch_size),
            seed=int(self.seed), val_score=val_score if self.early_stopping == "conditional"
            else None,
        )

    # ---------------------------------------------------------------- queries
    def class_log_likelihood(self, polar: Any) -> np.ndarray:
        """log P(x, y) for every class y: (N, n_classes), from ONE upward pass.

        The root is sum_c prior_c * Product([Y = c], block_c); with Y missing, the root's
        children carry block_c(x) = P(x | y = c), read off in the same pass.
        """
        self._check_fitted()
        grids = check_polar(polar, allow_missing=True)
        return self._over_group(lambda t: self._class_ll(apply(grids, t)))

    def _group(self) -> tuple[Transform, ...]:
        """The transforms every query sums over: the augmentation's group, or identity."""
        if not self.invariant:
            return ((0, False),)
        return group(self.augment_shifts, self.augment_mirror)

    def _over_group(self, log_value) -> np.ndarray:
        """log (1/|G| sum_g exp(log_value(g))), elementwise."""
        ts = self._group()
        if len(ts) == 1:
            return log_value(ts[0])
        stack = np.stack([log_value(t) for t in ts])
        top = stack.max(axis=0)
        top = np.where(np.isfinite(top), top, 0.0)
        return np.log(np.exp(stack - top).sum(axis=0) / len(ts)) + top

    def _class_ll(self, grids: np.ndarray) -> np.ndarray:
        """log P(x, y) of the one network (no group sum)."""
        net = self.network_
        root = int(net.root_index)
        children = net.child_idx[net.child_ptr[root] : net.child_ptr[root + 1]]
        pos = int(np.searchsorted(net.sum_nodes, root))
        lo, hi = int(net.sum_edge_ptr[pos]), int(net.sum_edge_ptr[pos + 1])
        with np.errstate(divide="ignore"):
            log_prior = np.log(np.asarray(net.weights[lo:hi], dtype=np.float64))
        return net.node_log_values(self._rows(grids), children) + log_prior

    def classify_and_score(self, polar: Any) -> tuple[np.ndarray, np.ndarray]:
        """(P(y | x) of shape (N, n_classes), log P(x) of shape (N,)) from one pass."""
        joint = self.class_log_likelihood(polar)
        mx = joint.max(axis=1, keepdims=True)
        mx = np.where(np.isfinite(mx), mx, 0.0)
        log_px = np.log(np.exp(joint - mx).sum(axis=1)) + mx[:, 0]
        with np.errstate(invalid="ignore"):
            proba = np.exp(joint - log_px[:, None])
        return proba, log_px

    def predict_proba(self, polar: Any) -> np.ndarray:
        """Class posterior P(y | x): (N, n_classes), rows sum to 1."""
        return self.classify_and_score(polar)[0]

    def predict(self, polar: Any) -> np.ndarray:
        """Most probable class per grid (argmax_y P(y | x)), as label strings."""
        proba = self.predict_proba(polar)
        return np.asarray(self.classes_)[np.argmax(proba, axis=1)]

    def score_samples(self, polar: Any) -> np.ndarray:
        """log P(x) = log sum_y P(y) P(x | y) per grid (the novelty score)."""
        self._check_fitted()
        grids = check_polar(polar, allow_missing=True)
        return self._over_group(
            lambda t: self.network_.log_likelihood(self._rows(apply(grids, t))))

    def score(self, polar: Any, labels: Sequence[str] | None = None) -> float:
        """Mean log P(x) (no labels) or accuracy of predict (with labels)."""
        if labels is None:
            return float(np.mean(self.score_samples(polar)))
        return float(np.mean(self.predict(polar) == np.asarray(labels).astype(str)))

    def complete(self, polar: Any, label: str | None = None,
                 method: str | None = None) -> np.ndarray:
        """Fill cells given as -1; observed cells are unchanged.

        ``method`` (default: the ``completion`` parameter): ``"max"``/``"mpe"``
        (max-product MPE), ``"sum"``/``"marginal_map"`` (sums upward, max downward:
        approximate marginal MAP of the missing cells) or ``"marginals"`` (per-cell
        argmax of the posterior). Without ``label`` the class is unknown too; with
        ``label`` the grid is completed conditioned on that class.
        """
        self._check_fitted()
        grids = check_polar(polar, allow_missing=True)
        y = None if label is None else np.float64(self._class_index(label))
        method = self.completion if method is None else method
        if method == "marginals":
            marg = self.cell_marginals(grids, label=label)
            return np.where(grids >= 0, grids, marg.argmax(axis=-1)).astype(np.int8)
        upward = COMPLETION_UPWARD.get(method)
        if upward is None:
            raise ValueError(f"completion: expected one of {sorted(COMPLETION_UPWARD)} or "
                             f"'marginals', got {method!r}")
        return self._mpe_over_group(grids, y, upward)

    def _mpe_over_group(self, grids: np.ndarray, y: Any, upward: str) -> np.ndarray:
        """MPE in the network copy (group element) the top sum picks: the largest
        max-product value (``upward="max"``) or evidence likelihood (``"sum"``)."""
        best = np.full(len(grids), -np.inf)
        out = np.array(grids, dtype=np.int8)
        ts = self._group()
        for t in ts:
            rows = self._rows(apply(grids, t), y)
            filled, val = self.network_.mpe(rows, upward=upward)
            if upward == "sum" and len(ts) > 1:
                val = self.network_.log_likelihood(rows)
            filled = invert(filled[:, :N_CELLS].reshape(grids.shape), t)
            better = val > best
            out[better] = filled[better]
            best = np.maximum(best, val)
        return out

    def generate(self, label: str) -> np.ndarray:
        """The MPE grid (21, 56) of a class: argmax_x P(x | y=label)."""
        self._check_fitted()
        empty = np.full((1, N_RINGS, N_ANGLES), -1, dtype=np.int64)
        return self.complete(empty, label=label, method="max")[0]

    def sample(self, label: str | None = None, n: int = 1, seed: int | None = None) -> np.ndarray:
        """Draw grids from P(x | y=label) (or P(x)): (n, 21, 56) int8."""
        self._check_fitted()
        evidence = np.full((n, N_CELLS + 1), -1.0)
        if label is not None:
            evidence[:, N_CELLS] = self._class_index(label)
        X = self.network_.sample(n, evidence=evidence, seed=seed)
        out = X[:, :N_CELLS].reshape(n, N_RINGS, N_ANGLES).astype(np.int8)
        ts = self._group()
        if len(ts) > 1:  # x = g^-1 z with z ~ P and g uniform has density P_G(x)
            pick = np.random.default_rng(seed).integers(len(ts), size=n)
            for i, t in enumerate(ts):
                out[pick == i] = invert(out[pick == i], t)
        return out

    def cell_marginals(self, polar: Any, chunk: int = 256,
                       label: str | None = None) -> np.ndarray:
        """P(x_cell = s | observed cells) for every cell: (N, 21, 56, 3).

        Observed cells get a one-hot row. One upward and one backward (derivative) pass
        give all cells at once: for a missing cell the indicator lambda[x=s] is 1 and
        P(x = s | e) = d log S / d lambda[x=s].
        """
        self._check_fitted()
        grids = check_polar(polar, allow_missing=True)
        ts = self._group()
        if len(ts) == 1:
            return self._cell_marginals(grids, chunk, label)
        # P_G(x_c | e) = sum_g P(g e) P(x_c | g e) / sum_g P(g e), each in g's frame
        y = None if label is None else np.float64(self._class_index(label))
        logw = np.stack([self.network_.log_likelihood(self._rows(apply(grids, t), y))
                         for t in ts])
        top = logw.max(axis=0)
        w = np.exp(logw - np.where(np.isfinite(top), top, 0.0))
        w /= np.where(w.sum(axis=0) > 0, w.sum(axis=0), 1.0)
        out = np.zeros(grids.shape + (N_STATES,))
        for wt, t in zip(w, ts):
            m = self._cell_marginals(apply(grids, t), chunk, label)
            out += wt[:, None, None, None] * np.moveaxis(invert(np.moveaxis(m, -1, 1), t), 1, -1)
        onehot = np.eye(N_STATES)[np.clip(grids, 0, None)]  # observed cells: exactly one-hot
        return np.where((grids >= 0)[..., None], onehot, out)

    def _cell_marginals(self, grids: np.ndarray, chunk: int, label: str | None) -> np.ndarray:
        """:meth:`cell_marginals` of the one network (no group sum)."""
        net = self.network_
        ind = np.flatnonzero((net.leaf_state >= 0) & (net.leaf_var < N_CELLS))
        var, state = net.leaf_var[ind], net.leaf_state[ind]
        n = grids.shape[0]
        y = None if label is None else np.float64(self._class_index(label))
        post = np.zeros((n, N_CELLS, N_STATES))
        for lo in range(0, n, chunk):
            rows = self._rows(grids[lo : lo + chunk], y)
            with np.errstate(over="ignore", invalid="ignore"):
                d = np.exp(net.log_derivatives(rows, nodes=ind))
            post[lo : lo + chunk, var, state] = np.nan_to_num(d)
        post = post.reshape(n, N_RINGS, N_ANGLES, N_STATES)
        total = post.sum(axis=-1, keepdims=True)
        post = np.where(total > 0, post / np.where(total > 0, total, 1), 1.0 / N_STATES)
        observed = grids >= 0
        onehot = np.eye(N_STATES)[np.clip(grids, 0, None)]
        return np.where(observed[..., None], onehot, post)

    # ------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> None:
        """Save the trained model (spnkit model file; JSON + npz, atomic)."""
        self._check_fitted()
        meta = {
            "dgsm": {
                "version": 1,
                "classes": list(self.classes_),
                "class_var": int(self.class_var_),
                "class_prior": [float(p) for p in self.class_prior_],
                "params": {
                    k: (str(v) if isinstance(v, Path) else v)
                    for k, v in self.get_params().items()
                    if not isinstance(v, dict)
                },
                "history": [float(h) for h in getattr(self, "history_", [])],
                "n_train": self.n_train_,
                "train_log_likelihood": [float(v) for v in self.train_log_likelihood_],
            }
        }
        self.network_.save(path, metadata=meta)

    @classmethod
    def load(cls, path: str | Path) -> DGSM:
        """Load a model written by :meth:`save`."""
        import spnkit

        net = spnkit.load(path)
        meta = (getattr(net, "metadata", None) or {}).get("dgsm")
        if meta is None:
            raise spnkit.ModelFileError(
                f"{path}: expected a DGSM model file (metadata key 'dgsm'), "
                "got a plain spnkit model"
            )
        try:
            model = cls._from_metadata(net, meta)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise spnkit.ModelFileError(
                f"{path}: DGSM metadata is malformed ({type(exc).__name__}: {exc}); expected "
                "the 'params', 'classes', 'class_var' and 'class_prior' written by DGSM.save"
            ) from None
        check_loaded(model, path)
        return model

    @classmethod
    def _from_metadata(cls, net: Any, meta: dict) -> DGSM:
        # files from before an option was added were trained without it
        params = {**PARAMS_BEFORE_FILES_HAD_THEM,
                  **{k: v for k, v in meta["params"].items() if k in cls._param_names()}}
        model = cls(**params)
        model.network_ = net
        model.architecture_ = model._resolve_architecture()
        model.classes_ = list(meta["classes"])
        model.class_var_ = int(meta["class_var"])
        model.class_prior_ = np.asarray(meta["class_prior"], dtype=np.float64)
        model.history_ = list(meta.get("history", []))
        model.n_train_ = int(meta.get("n_train", 0))
        model.train_log_likelihood_ = np.asarray(meta.get("train_log_likelihood", []))
        return model

    @classmethod
    def paper(cls, **overrides: Any) -> DGSM:
        """The authors' configuration (:data:`spnkit_dgsm.paper.PAPER_PARAMS`), e.g. ``seed=``."""
        from .paper import paper_params

        return cls(**paper_params(**overrides))


def em_iteration_cap(n: int) -> dict[str, int]:
    """DGSM parameters capping EM at ``n`` iterations in either architecture (hard EM
    of ``"dense"``, each member's soft EM of ``"mixture"``): what ``--max-iter`` sets."""
    return {"max_iter": n, "mixture_iter": n}


def _augment(grids: np.ndarray, y: np.ndarray, shifts: Sequence[int], mirror: bool = False):
    """The grids plus their cyclic shifts along the angle axis (rotations) and, with
    ``mirror``, the mirror image (angle -> -angle: bin j -> 55 - j) of all of those."""
    shifts = [int(k) % N_ANGLES for k in shifts]
    grids = np.concatenate([grids] + [np.roll(grids, k, axis=2) for k in shifts])
    copies = len(shifts) + 1
    if mirror:
        grids = np.concatenate([grids, grids[:, :, ::-1]])
        copies *= 2
    return grids, np.concatenate([y] * copies)


def _validation_rows(n: int, fraction: float, groups: Any, seed: int,
                     run: int = 40) -> np.ndarray:
    """Boolean mask of held-out rows: whole groups, or every k-th run of consecutive rows."""
    if not 0 < fraction < 1:
        raise ValueError(f"validation_fraction: expected a share in (0, 1), got {fraction!r}")
    if groups is not None:
        uniq = np.unique(groups)
        if len(uniq) < 2:
            raise ValueError(f"groups: expected at least 2 groups to hold one out, got {uniq}")
        k = max(1, int(round(fraction * len(uniq))))
        held = np.random.default_rng(seed).choice(uniq, size=k, replace=False)
        return np.isin(groups, held)
    blocks = np.arange(n) // run
    n_blocks = int(blocks.max()) + 1
    step = max(2, int(round(1 / fraction)))
    offset = int(np.random.default_rng(seed).integers(step))
    return (blocks % step) == (offset % step) if n_blocks > 1 else np.arange(n) % step == 0


def entropy(proba: np.ndarray) -> np.ndarray:
    """Shannon entropy (nats) of each row of a probability matrix."""
    p = np.clip(np.asarray(proba, dtype=np.float64), 1e-300, 1.0)
    return -np.sum(np.where(proba > 0, p * np.log(p), 0.0), axis=1)

