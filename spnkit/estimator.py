"""A scikit-learn style estimator around a network structure and :func:`spnkit.learn.fit`."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, DensityMixin

from .structure.nodes import Indicator, Leaf, Node, topological_order

__all__ = ["SPNEstimator"]


def _is_compiled(obj: Any) -> bool:
    return hasattr(obj, "log_likelihood") and hasattr(obj, "set_weights")


class SPNEstimator(DensityMixin, BaseEstimator):
    """Density estimator (and classifier, with a class variable) over an SPN structure.

    Args:
        structure: a structure root (:class:`spnkit.Node`), a compiled network
            (copied, never modified), a structure config (dict / TOML or YAML path,
            built with ``spnkit.dsl.build`` and ``seed``; a ``class_sum`` root
            gives the class variable), or a callable
            ``(n_features, rng) -> Node``.
        method, max_iter, tol, smoothing, init, seed, learn_leaves: passed to
            :func:`spnkit.learn.fit` (see there).
        class_var: index of the class variable in the network. Then ``X`` holds
            the other variables (in order), ``fit(X, y)`` trains the joint
            P(x, y), and ``predict`` / ``predict_proba`` give the class given x.
        fit_options: any further keyword arguments for :func:`spnkit.learn.fit`.
        verbose: progress bar and per-iteration log.

    Attributes after ``fit``: ``net_`` (the trained compiled network),
    ``history_`` (:class:`spnkit.learn.FitHistory`), ``class_var_`` (from
    ``class_var`` or the config), ``classes_`` (with a class variable),
    ``n_features_in_``.
    """

    def __init__(
        self,
        structure: Any = None,
        method: str = "hard_em",
        max_iter: int = 100,
        tol: float = 1e-4,
        smoothing: float | None = None,
        init: str | None = None,
        seed: int | None = None,
        learn_leaves: bool | None = None,
        class_var: int | None = None,
        fit_options: dict | None = None,
        verbose: bool = False,
    ) -> None:
        self.structure = structure
        self.method = method
        self.max_iter = max_iter
        self.tol = tol
        self.smoothing = smoothing
        self.init = init
        self.seed = seed
        self.learn_leaves = learn_leaves
        self.class_var = class_var
        self.fit_options = fit_options
        self.verbose = verbose

    # -- building ---------------------------------------------------------------
    def _build(self, n_features: int) -> Any:
        import spnkit

        s = self.structure
        if s is None:
            raise ValueError("structure: expected a Node, a compiled network, a config or a "
                             "callable (n_features, rng) -> Node, got None")
        if _is_compiled(s):
            return s.copy()
        if isinstance(s, Node):
            return spnkit.compile(s)
        if callable(s):
            root = s(n_features, np.random.default_rng(self.seed))
            return spnkit.compile(root)
        if isinstance(s, (dict, str)) or hasattr(s, "__fspath__"):
            from . import dsl

            builder = getattr(dsl, "build", None)
            if builder is None:  # pragma: no cover - depends on the DSL module
                raise ValueError("structure: a config needs spnkit.dsl.build, which is missing")
            out = builder(s, seed=0 if self.seed is None else self.seed)
            self._config_class_var = getattr(out, "class_var", None)
            root = getattr(out, "root", out)
            return root if _is_compiled(root) else spnkit.compile(root)
        raise TypeError(f"structure: expected a Node, a compiled network, a config or a "
                        f"callable, got {type(s).__name__}")

    def _class_states(self, net: Any) -> int:
        k = 0
        root = net.to_ir() if hasattr(net, "to_ir") else None
        if root is None:
            raise ValueError("class_var: cannot find the number of class states")
        for n in topological_order(root):
            if isinstance(n, Leaf) and n.var == self.class_var_:
                ns = n.num_states
                if ns is None and isinstance(n, Indicator):
                    ns = n.state + 1
                k = max(k, int(ns or 0))
        if k < 2:
            raise ValueError(f"class_var {self.class_var_}: expected a categorical variable with "
                             f">= 2 states in the network, found {k}")
        return k

    # -- data layout --------------------------------------------------------------
    def _full(self, X: Any, y: Any = None) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2:
            raise ValueError(f"X: expected a 2-D array (n_samples, n_features), got shape "
                             f"{X.shape}")
        cv = getattr(self, "class_var_", self.class_var)
        if cv is None:
            if y is not None:
                raise ValueError("y: given, but the estimator has no class_var; pass "
                                 "class_var=<index of the class variable>")
            return X
        col = np.full(len(X), -1.0)
        if y is not None:
            y = np.asarray(y)
            if y.shape != (len(X),):
                raise ValueError(f"y: expected shape ({len(X)},), got {y.shape}")
            if not hasattr(self, "classes_"):
                raise ValueError("y: estimator not fitted")
            idx = np.searchsorted(self.classes_, y)
            idx = np.clip(idx, 0, len(self.classes_) - 1)
            if np.any(self.classes_[idx] != y):
                bad = y[self.classes_[idx] != y][0]
                raise ValueError(f"y: label {bad!r} not among the classes {self.classes_.tolist()}")
            col = idx.astype(np.float64)
        return np.insert(X, cv, col, axis=1)

    # -- scikit-learn API ---------------------------------------------------------
    def fit(self, X: Any, y: Any = None) -> SPNEstimator:
        """Build (or copy) the network and train it on ``X`` (and ``y``)."""
        from .learn import fit as _fit

        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2:
            raise ValueError(f"X: expected a 2-D array (n_samples, n_features), got shape "
                             f"{X.shape}")
        self._config_class_var = None
        has_class = self.class_var is not None or y is not None
        net = self._build(X.shape[1] + (1 if has_class else 0))
        self.class_var_ = self.class_var if self.class_var is not None \
            else self._config_class_var
        if self.class_var_ is not None:
            if y is None:
                raise ValueError("y: the network has a class variable (class_var), so fit "
                                 "needs the class labels y")
            k = self._class_states(net)
            self.classes_ = np.unique(np.asarray(y))
            if len(self.classes_) > k:
                raise ValueError(f"y: {len(self.classes_)} distinct labels, but the class "
                                 f"variable has {k} states")
            if len(self.classes_) < k:
                self.classes_ = np.concatenate(
                    [self.classes_, np.arange(len(self.classes_), k)]
                ) if np.issubdtype(self.classes_.dtype, np.integer) else self.classes_
        data = self._full(X, y)
        opts = dict(self.fit_options or {})
        self.history_ = _fit(
            net, data, method=self.method, max_iter=self.max_iter, tol=self.tol,
            smoothing=self.smoothing, init=self.init, seed=self.seed,
            learn_leaves=self.learn_leaves, verbose=self.verbose,
            **({"class_var": self.class_var_} if self.class_var_ is not None
               and self.method == "gradient" else {}),
            **opts,
        )
        self.net_ = net
        self.n_features_in_ = X.shape[1]
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "net_"):
            raise ValueError(f"{type(self).__name__} is not fitted yet; call fit(X) first")

    def score_samples(self, X: Any) -> np.ndarray:
        """log p(x) per row (missing values marginalised; the class too)."""
        self._check_fitted()
        return self.net_.log_likelihood(self._full(X))

    def score(self, X: Any, y: Any = None) -> float:
        """Mean log-likelihood of ``X`` (``y`` is ignored, as for scikit-learn densities)."""
        return float(np.mean(self.score_samples(X)))

    def sample(self, n_samples: int = 1, seed: int | None = None):
        """Draw ``n_samples`` rows; with a class variable returns ``(X, y)``."""
        self._check_fitted()
        out = self.net_.sample(n_samples, seed=seed if seed is not None else self.seed)
        S = out[0] if isinstance(out, tuple) else out
        if self.class_var_ is None:
            return S
        y = self.classes_[S[:, self.class_var_].astype(np.int64)]
        return np.delete(S, self.class_var_, axis=1), y

    def predict_proba(self, X: Any) -> np.ndarray:
        """P(class | x) per row, columns in the order of ``classes_``."""
        self._check_fitted()
        if self.class_var_ is None:
            raise ValueError("predict_proba: needs class_var (the class variable's index)")
        base = self._full(X)
        logp = np.empty((len(base), len(self.classes_)))
        for k in range(len(self.classes_)):
            base[:, self.class_var_] = k
            logp[:, k] = self.net_.log_likelihood(base)
        logp -= logp.max(axis=1, keepdims=True)
        p = np.exp(logp)
        return p / p.sum(axis=1, keepdims=True)

    def predict(self, X: Any) -> np.ndarray:
        """Most probable class per row."""
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]

    def __sklearn_clone__(self) -> SPNEstimator:
        # the structure is shared: IR nodes are immutable and a compiled network is
        # copied by fit, so a clone can never change it
        params = self.get_params(deep=False)
        structure = params.pop("structure")
        return type(self)(structure=structure, **copy.deepcopy(params))
