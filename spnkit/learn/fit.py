"""``fit``: train a compiled network in place with hard EM, soft EM or gradients."""

from __future__ import annotations

import logging
import math
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from . import _netops
from .checkpoint import load_state, save_state
from .data import DataSource
from .em import UPWARD_KINDS, m_step
from .estep import LocalEStep, is_estep_source
from .history import Callback, FitHistory, IterationInfo
from .smoothing import check_smoothing, smoothing_at

__all__ = ["DGSM_HARD_EM", "METHODS", "fit"]

log = logging.getLogger("spnkit.learn")

METHODS = ("hard_em", "soft_em", "gradient")

#: The DGSM authors' hard-EM settings (Pronobis & Rao and their released code):
#: sums upward / max downward, weights started uniform(0, 1), counts started at 20
#: and kept across iterations, smoothing decayed with the iteration number,
#: stop when the mean log-likelihood changes by less than 0.05 (the paper: 300
#: iterations). The smoothing value and decay are our choice in their spirit.
DGSM_HARD_EM: dict[str, Any] = {
    "method": "hard_em",
    "upward": "sum",
    "weighted": True,
    "init": "random",
    "initial_count": 20.0,
    "accumulate": True,
    "smoothing": 1.0,
    "smoothing_decay": 0.0,
    "max_iter": 300,
    "tol": 0.05,
}


def _check_int(name: str, v: Any, low: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
        raise ValueError(f"{name}: expected an int >= {low}, got {v!r}")
    return int(v)


def _check_float(name: str, v: Any, low: float = 0.0, allow_inf: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a float, got {v!r}")
    f = float(v)
    if math.isnan(f) or f < low or (math.isinf(f) and not allow_inf):
        raise ValueError(f"{name}: expected a finite float >= {low}, got {v!r}")
    return f


def fit(
    net: Any,
    X: DataSource,
    method: str = "hard_em",
    *,
    max_iter: int = 100,
    tol: float = 1e-4,
    smoothing: float | None = None,
    smoothing_decay: float = 0.0,
    smoothing_schedule: str = "inverse",
    smoothing_min: float = 0.0,
    seed: int | None = None,
    init: str | None = None,
    upward: str = "sum",
    weighted: bool = True,
    initial_count: float = 0.0,
    accumulate: bool = False,
    learn_leaves: bool | None = None,
    leaf_smoothing: float | None = None,
    var_floor: float = 1e-6,
    objective: str = "generative",
    class_var: int | None = None,
    learning_rate: float = 0.05,
    batch_size: int = 256,
    betas: tuple[float, float] = (0.9, 0.999),
    chunk_size: int | None = None,
    verbose: bool | None = None,
    callbacks: Sequence[Callback] | Callback = (),
    checkpoint: str | None = None,
    checkpoint_every: int = 1,
    resume: bool | str = False,
    client: Any = None,
    estep: Any = None,
) -> FitHistory:
    """Train ``net`` in place and return its :class:`FitHistory`.

    Training starts from the network's current parameters unless ``init`` says
    otherwise. ``history[i]`` is the mean training log-likelihood *before* update
    ``i`` (``history[0]`` = starting point); training stops after ``max_iter``
    updates (then the last entry is the value after the last update), when the
    mean log-likelihood changes by less than ``tol`` between two updates, or when
    a callback returns True.

    Args:
        net: a compiled network (``spnkit.compile(root)``).
        X: rows of shape (n, num_vars) as for ``net.log_likelihood`` (missing =
            -1 / NaN), or chunks: a list of arrays, ``ArrayChunks``/``NpyChunks``,
            or a callable returning a fresh iterable of arrays. Statistics are
            summed over chunks, so the result equals training on the concatenation.
        method: ``"hard_em"`` (MPE counts), ``"soft_em"`` (exact expected counts)
            or ``"gradient"`` (Adam on log-weights, mini-batches).
        max_iter: maximum number of updates (epochs for ``"gradient"``). Paper: 300.
        tol: stop when ``|LL_t - LL_{t-1}| < tol`` (mean per row). Authors: 0.05.
        smoothing: additive smoothing ``s`` of the M step (a Dirichlet prior):
            weights proportional to counts + s. ``0.0`` = maximum likelihood.
            Default 1.0 for EM; not used by ``"gradient"`` (softmax weights stay
            positive).
        smoothing_decay, smoothing_schedule, smoothing_min: decay of ``s`` with
            the iteration number ``t``: ``"inverse"`` ``s / (1 + decay t)``,
            ``"exponential"`` ``s exp(-decay t)``, floored at ``smoothing_min``.
        seed: seeds ``init="random"`` and the gradient's mini-batch shuffling.
        init: None (current parameters), ``"uniform"`` or ``"random"`` (weights
            uniform(0, 1) then normalised, as the DGSM authors; with
            ``learn_leaves`` leaf parameters are randomised too).
        upward: hard EM upward pass, ``"sum"`` (the DGSM paper's best) or
            ``"max"`` (Poon & Domingos).
        weighted: hard EM downward choice by ``w_c * S_c`` (True) or by ``S_c``
            alone (False, the "unweighted" variant).
        initial_count: count every edge starts with (authors: 20).
        accumulate: keep the counts across iterations (authors' hard EM: True), so
            iteration t uses ``initial_count + sum of counts so far``; otherwise
            ``initial_count + counts of this iteration``. (With soft EM this gives
            up the guarantee that the likelihood never decreases.)
        learn_leaves: learn the leaf parameters (categorical/Bernoulli
            probabilities, Gaussian mean and variance) too. Default (None): True for
            EM, so ``fit`` learns every parameter; ``False`` freezes the leaves.
            ``method="gradient"`` learns sum weights only (None means False there).
        leaf_smoothing: additive smoothing of leaf state counts (default: ``smoothing``).
        var_floor: minimum variance of learnt Gaussian leaves.
        objective: gradient objective, ``"generative"`` (log P(x)) or
            ``"discriminative"`` (log P(y | x) for the class variable ``class_var``).
        class_var: index of the class variable in X (discriminative gradient).
        learning_rate, batch_size, betas: Adam settings for ``"gradient"``.
        chunk_size: process in-memory X in chunks of this many rows (bounds memory).
        verbose: progress bar + per-iteration log; default: on when stderr is a tty.
        callbacks: functions called with an :class:`IterationInfo` after every
            update; returning True stops training (e.g. :class:`EarlyStopping`).
        checkpoint: directory where the model and training state are saved every
            ``checkpoint_every`` updates and when training stops.
        resume: True (resume from ``checkpoint`` if it holds a checkpoint, else
            start fresh) or a checkpoint directory (must exist): continue an
            interrupted run (same options) from its state; ``max_iter`` counts all
            updates, before and after the interruption.
        estep: an E-step source (see :mod:`spnkit.learn.estep`), e.g.
            ``spnkit.distributed.ClusterStats(client, net, X)``: the E steps and
            likelihoods come from it instead of local passes over ``X``; hard and
            soft EM only. ``net.fit(X, client=client)`` builds the Dask one.
        client: an E-step source (kept for the old spelling; same as ``estep``).
            A Dask client itself is accepted by ``CompiledSPN.fit`` (which builds
            the source), not here: the learning layer does not import
            :mod:`spnkit.distributed`.

    Raises:
        ValueError / TypeError: empty data, wrong number of variables, states out
            of range, unknown options (the message names the option and value).
    """
    if method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    max_iter = _check_int("max_iter", max_iter, 0)
    tol = _check_float("tol", tol, allow_inf=True)
    if smoothing is None:
        smoothing = 0.0 if method == "gradient" else 1.0
    check_smoothing(smoothing, smoothing_decay, smoothing_schedule, smoothing_min)
    if method == "gradient" and smoothing != 0.0:
        raise ValueError("smoothing: not used by method='gradient' (softmax weights stay "
                         f"positive); expected 0.0 or None, got {smoothing!r}")
    if init not in (None, "uniform", "random"):
        raise ValueError(f"init: expected None, 'uniform' or 'random', got {init!r}")
    if upward not in UPWARD_KINDS:
        raise ValueError(f"upward: expected one of {UPWARD_KINDS}, got {upward!r}")
    initial_count = _check_float("initial_count", initial_count)
    var_floor = _check_float("var_floor", var_floor)
    if var_floor <= 0:
        raise ValueError(f"var_floor: expected a positive float, got {var_floor!r}")
    if leaf_smoothing is not None:
        leaf_smoothing = _check_float("leaf_smoothing", leaf_smoothing)
    checkpoint_every = _check_int("checkpoint_every", checkpoint_every, 1)
    if chunk_size is not None:
        chunk_size = _check_int("chunk_size", chunk_size, 1)
    if client is not None:
        if estep is not None:
            raise ValueError("client, estep: pass one E-step source, got both")
        if not is_estep_source(client):
            raise TypeError("client: spnkit.learn.fit expects an E-step source (an object with "
                            "e_step and mean_loglik, e.g. spnkit.distributed.ClusterStats); "
                            f"got {type(client).__name__}; to pass a Dask client call "
                            "net.fit(X, client=client)")
        estep, client = client, None
    if estep is not None and not is_estep_source(estep):
        raise TypeError(f"estep: expected an E-step source (e_step and mean_loglik methods), "
                        f"got {type(estep).__name__}")
    if learn_leaves is None:
        learn_leaves = method != "gradient"
    if callable(callbacks):
        callbacks = [callbacks]
    callbacks = list(callbacks)
    if method == "gradient":
        if learn_leaves:
            raise ValueError("learn_leaves: leaf learning is done by EM; method='gradient' "
                             "learns sum weights only")
        if objective not in ("generative", "discriminative"):
            raise ValueError("objective: expected 'generative' or 'discriminative', got "
                             f"{objective!r}")
        if objective == "discriminative" and class_var is None:
            raise ValueError("class_var: objective='discriminative' needs the index of the "
                             "class variable in X, got None")
    if class_var is not None:
        class_var = _check_int("class_var", class_var, 0)
        if class_var >= _netops.num_vars(net):
            raise ValueError(f"class_var: expected a variable index < "
                             f"{_netops.num_vars(net)}, got {class_var}")

    if estep is not None:
        if method == "gradient":
            raise ValueError("estep: distributed training supports method='hard_em' and "
                             "'soft_em', got method='gradient'")
        engine, source = estep, None
    else:
        engine = LocalEStep(X, chunk_size)
        source = engine.source
    rng = np.random.default_rng(seed)
    state: dict[str, Any] = {"iteration": 0, "accum": None, "adam": None}
    history = FitHistory(method=method)

    resume_dir = checkpoint if resume is True else (resume or None)
    if resume is True and checkpoint is None:
        raise ValueError("resume=True: needs checkpoint=<directory> to resume from")
    saved = load_state(resume_dir) if resume_dir is not None else None
    if saved is None and resume not in (False, None, True):
        raise FileNotFoundError(f"resume: no checkpoint in {resume_dir!r} (expected "
                                "state.json and state.npz written by fit(checkpoint=...))")
    if saved is not None:
        if saved["method"] != method:
            raise ValueError(f"resume: the checkpoint in {resume_dir!r} was made by method "
                             f"{saved['method']!r}, not {method!r}")
        _netops.set_params(net, saved["params"])
        state = saved["state"]
        rng.bit_generator.state = saved["rng"]
        history = saved["history"]
    else:
        if init is not None:
            _netops.init_params(net, init, rng, learn_leaves)

    if verbose is None:
        verbose = bool(getattr(sys.stderr, "isatty", lambda: False)())
    bar = None
    if verbose:
        from tqdm.auto import tqdm

        bar = tqdm(total=max_iter, initial=state["iteration"], desc=f"fit {method}",
                   leave=True)

    ptr = _netops.edge_ptr(net)
    hard = method == "hard_em"

    def evaluate() -> float:
        if method == "gradient" and objective == "discriminative":
            tot, n = 0.0, 0
            for chunk in source.chunks(chunk_size):
                chunk = _netops.check_data(net, chunk)
                tot += float(np.sum(_conditional_ll(net, chunk, class_var)))
                n += len(chunk)
            return tot / n
        return engine.mean_loglik(net)

    def save_now() -> None:
        if checkpoint is not None:
            save_state(checkpoint, net, method, state, rng, history)

    if method != "gradient" and state["accum"] is None:
        state["accum"] = np.full(ptr[-1], initial_count)

    stopped_by = "max_iter"
    prev_ll = history[-1] if len(history) else None
    pending_ll = None  # LL of the current parameters, if already known
    try:
        while True:
            it = state["iteration"]
            if it >= max_iter:
                if pending_ll is None:
                    pending_ll = evaluate()
                if len(history) == it:
                    history.append(pending_ll)
                break
            t0 = time.perf_counter()
            s_t = smoothing_at(it, smoothing, smoothing_decay, smoothing_schedule,
                               smoothing_min)
            if method == "gradient":
                ll = pending_ll if pending_ll is not None else evaluate()
                if prev_ll is not None and abs(ll - prev_ll) < tol:
                    if len(history) == it:
                        history.append(ll)
                    stopped_by = "tol"
                    break
                _gradient_epoch(net, source, ptr, rng, state, objective, class_var,
                                learning_rate, batch_size, betas, chunk_size)
            else:
                stats = engine.e_step(net, hard=hard, upward=upward, weighted=weighted,
                                      learn_leaves=learn_leaves)
                ll = stats.mean_loglik
                if not math.isfinite(ll):
                    raise ValueError(
                        "training data has zero probability under the current network "
                        f"(mean log-likelihood {ll}); use smoothing > 0 or init='uniform'"
                    )
                if prev_ll is not None and abs(ll - prev_ll) < tol:
                    if len(history) == it:
                        history.append(ll)
                    stopped_by = "tol"
                    break
                prior = state["accum"]
                if accumulate:
                    state["accum"] = prior + stats.edge_counts
                m_step(net, stats, smoothing=s_t, prior_counts=prior,
                       leaf_smoothing=leaf_smoothing, var_floor=var_floor)
            if len(history) == it:
                history.append(ll)
            seconds = time.perf_counter() - t0
            history.times.append(seconds)
            history.smoothing.append(s_t)
            state["iteration"] = it + 1
            history.n_iter = it + 1
            prev_ll = ll
            pending_ll = None
            log.info("%s iter %d  mean LL %.6f  %.3f s", method, it, ll, seconds)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(ll=f"{ll:.4f}", s=f"{seconds:.2f}")
            stop = False
            info = IterationInfo(it + 1, ll, seconds, net, history)
            for cb in callbacks:
                if cb(info):
                    stop = True
            if checkpoint is not None and (it + 1) % checkpoint_every == 0:
                save_now()
            if stop:
                stopped_by = "callback"
                break
    except KeyboardInterrupt:
        stopped_by = "interrupt"
        log.warning("%s interrupted after %d updates; parameters are those of the last "
                    "complete update", method, state["iteration"])
    finally:
        if bar is not None:
            bar.close()
    history.n_iter = state["iteration"]
    history.converged = stopped_by == "tol"
    history.stopped_by = stopped_by
    save_now()
    return history


def _conditional_ll(net: Any, X: np.ndarray, class_var: int) -> np.ndarray:
    y = X[:, class_var]
    if np.any(np.isnan(y.astype(np.float64))) or np.any(y < 0):
        raise ValueError(f"class_var {class_var}: every row needs an observed class for "
                         "discriminative training, got missing values")
    Xm = X.copy()
    Xm[:, class_var] = -1
    return net.log_likelihood(X) - net.log_likelihood(Xm)


def _gradient_epoch(net, source, ptr, rng, state, objective, class_var, lr, batch_size,
                    betas, chunk_size) -> None:
    from .gradient import Adam, log_weight_gradient

    if state["adam"] is None:
        state["adam"] = Adam.for_net(net, lr, betas).to_state()
    opt = Adam.from_state(state["adam"])
    for chunk in source.chunks(chunk_size):
        chunk = _netops.check_data(net, chunk)
        order = rng.permutation(len(chunk))
        for start in range(0, len(chunk), batch_size):
            batch = chunk[order[start : start + batch_size]]
            grad, _ = log_weight_gradient(net, batch, objective, class_var, ptr)
            opt.step(net, grad, ptr)
    state["adam"] = opt.to_state()
