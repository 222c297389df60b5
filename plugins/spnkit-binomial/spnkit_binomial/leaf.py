"""The Binomial leaf, following spnkit's vectorised leaf protocol (see spnkit.Leaf)."""

from __future__ import annotations

import math

import numpy as np
from scipy.special import gammaln

from spnkit import InvalidStructureError, Leaf

__all__ = ["Binomial"]


class Binomial(Leaf):
    """Binomial(trials, p) over a count variable with states 0..trials (missing = -1)."""

    __slots__ = ("p", "trials")
    kind = "binomial"
    value_type = "categorical"

    def __init__(self, var: int, trials: int, p: float, name: str | None = None) -> None:
        super().__init__(var, name)
        if isinstance(trials, bool) or not isinstance(trials, (int, np.integer)):
            raise TypeError(f"Binomial trials: expected an int, got {trials!r}")
        object.__setattr__(self, "trials", int(trials))
        object.__setattr__(self, "p", float(p))
        self._freeze()

    @property
    def num_states(self) -> int:
        return self.trials + 1

    def _repr(self) -> str:
        return f"Binomial(var={self.var}, trials={self.trials}, p={self.p}, name={self.name!r})"

    def check_params(self) -> None:
        if self.trials < 1:
            raise InvalidStructureError(f"{self.label()}: trials must be >= 1, got {self.trials}")
        if not (math.isfinite(self.p) and 0.0 <= self.p <= 1.0):
            raise InvalidStructureError(f"{self.label()}: p must be in [0, 1], got {self.p}")

    @classmethod
    def pack(cls, leaves):
        return {"trials": np.array([lf.trials for lf in leaves], dtype=np.int64),
                "p": np.array([lf.p for lf in leaves], dtype=np.float64)}

    @classmethod
    def unpack(cls, params, i, var, name):
        return cls(var, int(params["trials"][i]), float(params["p"][i]), name=name)

    @staticmethod
    def _log_pmf(k, n, p):
        with np.errstate(divide="ignore", invalid="ignore"):
            lc = gammaln(n + 1) - gammaln(k + 1) - gammaln(n - k + 1)
            a = np.where(k > 0, k * np.log(p), 0.0)
            b = np.where(n - k > 0, (n - k) * np.log1p(-p), 0.0)
        return lc + a + b

    @staticmethod
    def log_prob(values, params):
        n = params["trials"][None, :].astype(np.float64)
        p = params["p"][None, :]
        v = np.nan_to_num(values, nan=-1.0)
        missing = v < 0
        inr = (~missing) & (v <= n)
        k = np.where(inr, v, 0.0)
        lp = np.where(inr, Binomial._log_pmf(k, n, p), -np.inf)
        return np.where(missing, 0.0, lp)

    @staticmethod
    def mode(params):
        n, p = params["trials"], params["p"]
        return np.minimum(np.floor((n + 1) * p), n).astype(np.float64)

    @staticmethod
    def max_log_prob(params):
        n = params["trials"].astype(np.float64)
        return Binomial._log_pmf(Binomial.mode(params), n, params["p"])

    @staticmethod
    def sample(params, idx, rng):
        return rng.binomial(params["trials"][idx], params["p"][idx]).astype(np.float64)

    @staticmethod
    def suff_stats(values, resp, params):
        """``counts[j]`` = (sum r, sum r x) over observed values of leaf j."""
        obs = ~(np.isnan(values) | (values < 0))
        r = np.where(obs, resp, 0.0)
        x = np.where(obs, values, 0.0)
        return {"counts": np.stack([r.sum(0), (r * x).sum(0)], axis=1)}
