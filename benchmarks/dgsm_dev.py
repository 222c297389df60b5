"""Development-set experiments for DGSM training (simulator seed 1, never seed 0).

    python benchmarks/dgsm_dev.py --folds 0 1 2 3 --params '{"objective": "hybrid"}'

Leave-one-floor-out on the development building: classification (mean per-class
recall), novelty AUC of log P(x), completion of a masked 90-degree view (MPE and
per-cell max-marginals), fit seconds. ``--nb K`` runs the per-class mixture of K
naive-Bayes components (soft EM, numpy) as a reference instead of DGSM.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from spnkit_dgsm.baselines.classify import classification_rate
from spnkit_dgsm.baselines.completion import make_view_masks
from spnkit_dgsm.data.sources import default_dataset
from spnkit_dgsm.experiment import floor_split
from spnkit_dgsm.model import DGSM
from spnkit_dgsm.tasks.queries import roc


def nb_mixture(train_x, train_y, classes, k, iters=60, seed=0, alpha=0.5):
    """Per-class mixture of k naive-Bayes components (soft EM); returns a scorer."""
    rng = np.random.default_rng(seed)
    models = []
    for c in classes:
        x = train_x[train_y == c].reshape(-1, 1176)
        oh = np.eye(3)[x]  # (n, d, 3)
        r = rng.dirichlet(np.ones(k), size=len(x))
        for _ in range(iters):
            pi = r.sum(0) + 1e-3
            th = np.einsum("nk,nds->kds", r, oh) + alpha
            th /= th.sum(-1, keepdims=True)
            lt = np.log(th)
            lj = np.einsum("nds,kds->nk", oh, lt) + np.log(pi / pi.sum())
            r = np.exp(lj - lj.max(1, keepdims=True))
            r /= r.sum(1, keepdims=True)
        models.append((np.log(pi / pi.sum()), lt))
    prior = np.array([np.mean(train_y == c) for c in classes])

    def joint(x):
        oh = np.eye(3)[x.reshape(len(x), -1)]
        out = []
        for (lpi, lt), p in zip(models, prior):
            lj = np.einsum("nds,kds->nk", oh, lt) + lpi
            m = lj.max(1)
            out.append(m + np.log(np.exp(lj - m[:, None]).sum(1)) + np.log(p))
        return np.stack(out, 1)

    return joint


HYBRID_KEYS = ("objective", "discriminative_weight", "hybrid_epochs", "learning_rate",
               "batch_size", "patience", "validation_fraction", "early_stopping", "completion")
CACHE = "/tmp/w11/em_cache"
DATA_OPTIONS: dict = {}  # simulator options of the dev building (e.g. turned frames)


def fit_cached(train, params, seed, f):
    """EM solutions are cached per (EM params, fold, seed); the hybrid stage runs on top."""
    import hashlib
    import os

    from spnkit_dgsm.model import _validation_rows
    from spnkit_dgsm.structure import set_class_prior

    extra_soft = int(params.pop("extra_soft_iter", 0))
    base = {k: v for k, v in params.items() if k not in HYBRID_KEYS}
    parts = [base, seed, f] + ([DATA_OPTIONS] if DATA_OPTIONS else [])
    key = hashlib.sha1(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:12]
    path = f"{CACHE}/{key}.spn"
    os.makedirs(CACHE, exist_ok=True)
    t0 = time.perf_counter()
    if os.path.exists(path):
        model = DGSM.load(path)
        em_s = json.load(open(path + ".json"))["em_s"]
    else:
        model = DGSM(seed=seed, **base).fit(train.polar, train.label)
        em_s = time.perf_counter() - t0
        model.save(path)
        json.dump({"em_s": em_s, "info": model.train_info_}, open(path + ".json", "w"))
    model.set_params(**params)
    if extra_soft:  # soft EM run on from the (hard + short soft) EM solution
        t1 = time.perf_counter()
        y = np.array([model.classes_.index(c) for c in train.label], dtype=np.float64)
        h = model.network_.fit(model._rows(train.polar.astype(np.int64), y), method="soft_em",
                               max_iter=extra_soft, tol=1e-6, smoothing=0.01)
        set_class_prior(model.network_, model.class_prior_)
        em_s += time.perf_counter() - t1
        model.extra_soft_ = [round(float(v), 3) for v in h]
        model.train_log_likelihood_ = model.score_samples(train.polar)
    model.em_seconds_ = em_s
    if params.get("objective") == "hybrid":
        t1 = time.perf_counter()
        y = np.array([model.classes_.index(c) for c in train.label], dtype=np.float64)
        val = _validation_rows(len(y), model.validation_fraction, None, model.seed)
        model.hybrid_history_ = model._fit_hybrid(model.network_, train.polar.astype(np.int64),
                                                  y, val)
        set_class_prior(model.network_, model.class_prior_)
        model.train_info_ = {"hybrid_s": time.perf_counter() - t1, "em_s": em_s,
                             "epochs": len(model.hybrid_history_) - 1,
                             "hist": [round(h, 3) for h in model.hybrid_history_]}
        model.train_log_likelihood_ = model.score_samples(train.polar)
    else:
        model.train_info_ = {"em_s": em_s, "soft": getattr(model, "extra_soft_", None)}
    return model


def run_fold(ds, f, params, nb, seed):
    train, test, novel = floor_split(ds, f)
    masks = make_view_masks(len(test), seed=20_000 + f, bins=14)
    masked = test.polar.astype(np.int64).copy()
    masked[masks] = -1
    t0 = time.perf_counter()
    out = {"floor": f}
    if nb:
        classes = ["corridor", "doorway", "small_office", "large_office"]
        joint = nb_mixture(train.polar, train.label, classes, nb, seed=seed)
        out["fit_s"] = time.perf_counter() - t0
        j = joint(test.polar)
        pred = np.asarray(classes)[j.argmax(1)]
        lse = lambda a: a.max(1) + np.log(np.exp(a - a.max(1, keepdims=True)).sum(1))
        known_s, novel_s = lse(j), lse(joint(novel.polar)) if len(novel) else None
    else:
        model = fit_cached(train, params, seed, f)
        out["fit_s"] = time.perf_counter() - t0
        classes = model.classes_
        pred = model.predict(test.polar)
        known_s = model.score_samples(test.polar)
        novel_s = model.score_samples(novel.polar) if len(novel) else None
        for name, fill in (("mpe", lambda: model.complete(masked, method="mpe")),
                           ("marg", lambda: model.complete(masked, method="marginals")),
                           ("mm", lambda: model.complete(masked, method="marginal_map")),
                           ("default", lambda: model.complete(masked))):
            try:
                filled = fill()
            except TypeError:
                if name != "default":
                    continue
                filled = fill()
            out["cmp_" + name] = float(np.mean(filled[masks] == test.polar[masks]))
        out["train_ll"] = float(np.mean(model.train_log_likelihood_))
        out["test_ll"] = float(np.mean(known_s))
        out["info"] = getattr(model, "train_info_", None)
    out["cls"] = classification_rate(test.label, pred, list(classes))[0]
    if novel_s is not None:
        out["auc"] = roc(known_s, novel_s)["auc"]
        # likelihood ratio against independent per-cell marginals of the training grids
        oh = np.eye(3)[train.polar.reshape(len(train), -1)]
        lb = np.log((oh.sum(0) + 1) / (len(train) + 3))
        bg = lambda x: np.einsum("nds,ds->n", np.eye(3)[x.reshape(len(x), -1)], lb)
        out["auc_lr"] = roc(known_s - bg(test.polar), novel_s - bg(novel.polar))["auc"]
        out["_k"], out["_n"] = known_s.tolist(), novel_s.tolist()
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--folds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--params", default="{}")
    ap.add_argument("--nb", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tag", default="")
    ap.add_argument("--turned", action="store_true", help="dev building with turned frames")
    args = ap.parse_args()
    if args.turned:
        DATA_OPTIONS["floor_turns"] = "turned"
    ds = default_dataset(seed=1, **DATA_OPTIONS)
    params = json.loads(args.params)
    rows = []
    for f in args.folds:
        r = run_fold(ds, f, params, args.nb, args.seed + f)
        rows.append(r)
        print(json.dumps({k: v for k, v in r.items() if not k.startswith("_")}), flush=True)
    keys = [k for k in rows[0] if k not in ("floor", "info") and not k.startswith("_")]
    mean = {k: float(np.mean([r[k] for r in rows if k in r])) for k in keys}
    if all("_k" in r for r in rows):
        mean["auc_pooled"] = roc(np.concatenate([r["_k"] for r in rows]),
                                 np.concatenate([r["_n"] for r in rows]))["auc"]
    print("MEAN", args.tag, args.params, "nb=%d" % args.nb, json.dumps(mean), flush=True)


if __name__ == "__main__":
    main()
