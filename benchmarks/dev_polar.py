"""Dev-set comparison of DGSM structure configs (simulator seed 1 only; never seed 0).

Per leave-one-floor-out fold: fit ``DGSM(config=...)`` (its default hard-EM training),
then classification rate (mean per-class recall), novelty AUC (log P(x), known test
places vs novel places of the test floor), completion of a masked 90-degree view
(14 angle bins x 21 rings, MPE) and fit seconds; also the network size.

    python benchmarks/dev_polar.py --config default --config spnkit_dgsm/configs/dgsm_polar.toml
    python benchmarks/dev_polar.py --folds 0 1 --config ...
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from spnkit_dgsm.baselines.classify import classification_rate
from spnkit_dgsm.baselines.completion import make_view_masks
from spnkit_dgsm.data import default_dataset
from spnkit_dgsm.experiment import floor_split
from spnkit_dgsm.model import DGSM
from spnkit_dgsm.tasks.queries import novelty

DEV_SEED = 1  # the development building; seed 0 is the evaluation building


def run_fold(ds, k: int, floor: int, config, params: dict) -> dict:
    train, test, novel = floor_split(ds, floor)
    masks = make_view_masks(len(test), seed=10_000 + DEV_SEED * 100 + k, bins=14)
    t0 = time.perf_counter()
    model = DGSM(config=config, seed=DEV_SEED + k, **params).fit(train.polar, train.label)
    fit_s = time.perf_counter() - t0
    classes = list(model.classes_)
    pred = np.asarray(classes)[np.argmax(model.predict_proba(test.polar), axis=1)]
    rate, _, _ = classification_rate(test.label, pred, classes)
    nov = novelty(model, test.polar, novel.polar if len(novel) else None)
    masked = test.polar.astype(np.int64).copy()
    masked[masks] = -1
    filled = model.complete(masked)
    comp = float(np.mean(filled[masks] == test.polar[masks]))
    marg = model.cell_marginals(masked).argmax(axis=-1)
    comp_marg = float(np.mean(marg[masks] == test.polar[masks]))
    net = model.network_
    return {"fold": k, "floor": floor, "classification": rate, "auc": nov.get("auc"),
            "completion_mpe": comp, "completion_marginal": comp_marg, "fit_s": fit_s,
            "train_ll": float(np.mean(model.train_log_likelihood_)),
            "test_ll": float(np.mean(model.score_samples(test.polar))),
            "hard_iter": int(model.n_hard_iter_),
            "edges": int(net.num_edges) if hasattr(net, "num_edges") else None,
            "model": model}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--config", action="append", required=True,
                   help='"default" or a config path (repeatable)')
    p.add_argument("--folds", type=int, nargs="*", default=None)
    p.add_argument("--params", default="{}", help="JSON DGSM keyword arguments")
    p.add_argument("--png", default=None, help="save generated prototypes of the last config")
    p.add_argument("--out", default=None, help="append JSON lines here")
    args = p.parse_args()
    ds = default_dataset(seed=DEV_SEED)
    floors = sorted(int(f) for f in np.unique(ds.floor[ds.known_mask()]))
    folds = range(len(floors)) if args.folds is None else args.folds
    params = json.loads(args.params)
    print(f"load: {os.getloadavg()}")
    for cfg in args.config:
        config = None if cfg == "default" else cfg
        rows = []
        for k in folds:
            r = run_fold(ds, k, floors[k], config, params)
            model = r.pop("model")
            rows.append(r)
            print(cfg, json.dumps(r), flush=True)
            if args.out:
                with open(args.out, "a") as fh:
                    fh.write(json.dumps({"config": cfg, "params": params, **r}) + "\n")
        for key in ("classification", "auc", "completion_mpe", "completion_marginal", "fit_s",
                    "train_ll", "test_ll"):
            vals = [r[key] for r in rows if r[key] is not None]
            print(f"{cfg} {key}: mean {np.mean(vals):.4f} median {np.median(vals):.4f}")
        if args.png:
            save_prototypes(model, args.png)


def save_prototypes(model, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    classes = list(model.classes_)
    fig, axes = plt.subplots(1, len(classes), figsize=(3 * len(classes), 3),
                             subplot_kw={"projection": "polar"})
    theta = np.linspace(0, 2 * np.pi, 57)
    radius = np.arange(22)
    for ax, c in zip(axes, classes):
        g = model.generate(c)
        ax.pcolormesh(theta, radius, g, cmap="gray_r", vmin=0, vmax=2)
        ax.set_title(c)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.savefig(path, dpi=80)
    plt.close(fig)


if __name__ == "__main__":
    main()
