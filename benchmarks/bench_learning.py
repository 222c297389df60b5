"""Learning benchmark: density estimation on scikit-learn's digits + DGSM-size EM timing.

Part 1 (density estimation): ``sklearn.datasets.load_digits`` (1797 images, 8x8),
binarised at grey level 8, fixed stratified 70/30 split (random_state=0). A RAT-SPN
and a dense random network over the 64 binary variables (indicator leaves) are
trained with hard EM, soft EM and gradient (Adam); reported: test log-likelihood
per image (nats), training log-likelihood, seconds per iteration. Baselines from
scikit-learn: independent Bernoulli pixels (BernoulliNB with a single class) and
a 10-component Bernoulli mixture with the digit labels as components
(BernoulliNB joint log-probability, log-sum-exp over classes).

Part 2 (speed): one hard-EM and one soft-EM iteration (E step + M step) of the
DGSM-size network (``benchmarks/dgsm_net.py``) over 2000 random grids, and the
check that the soft-EM iteration does not lower the likelihood. SPFlow is not run
side by side (its 1.x layer API would need a separate DGSM builder); the ratio is
to the SPFlow figure quoted in the issue.

Run: ``python benchmarks/bench_learning.py`` (``--quick`` for fewer iterations).
The machine is shared; timings are wall-clock best-of-``--repeat``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numba
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import spnkit
from spnkit import Indicator
from spnkit.learn import e_step, fit, m_step


def digits_data(seed: int = 0):
    from sklearn.datasets import load_digits
    from sklearn.model_selection import train_test_split

    d = load_digits()
    X = (d.data >= 8).astype(np.float64)
    return train_test_split(X, d.target, test_size=0.3, random_state=seed, stratify=d.target)


def _inputs(n_vars: int):
    from spnkit.generators import InputGroup

    return [InputGroup([Indicator(v, 0, 2), Indicator(v, 1, 2)], var=v) for v in range(n_vars)]


def ratspn(n_vars: int, seed: int = 0):
    from spnkit.generators import generate_ratspn

    rng = np.random.default_rng(seed)
    out = generate_ratspn(_inputs(n_vars), {"depth": 4, "repetitions": 8, "sums": 8,
                                            "input_distributions": 8, "top_sums": 1}, rng)
    return out[0]


def dense(n_vars: int, seed: int = 0):
    from spnkit.generators import generate_dense

    rng = np.random.default_rng(seed)
    out = generate_dense(_inputs(n_vars), {"decompositions": 2, "subsets": 2, "mixtures": 4,
                                           "top_sums": 1, "input_mixtures": 2}, rng)
    return out[0]


def baselines(Xtr, ytr, Xte) -> list[tuple[str, float, float]]:
    from scipy.special import logsumexp
    from sklearn.naive_bayes import BernoulliNB

    rows = []
    ind = BernoulliNB(alpha=1.0).fit(Xtr, np.zeros(len(Xtr)))
    rows.append(("independent Bernoulli (BernoulliNB, 1 class)",
                 float(np.mean(ind.predict_joint_log_proba(Xtr))),
                 float(np.mean(ind.predict_joint_log_proba(Xte)))))
    mix = BernoulliNB(alpha=1.0).fit(Xtr, ytr)
    rows.append(("10-comp. Bernoulli mixture (BernoulliNB by label)",
                 float(np.mean(logsumexp(mix.predict_joint_log_proba(Xtr), axis=1))),
                 float(np.mean(logsumexp(mix.predict_joint_log_proba(Xte), axis=1)))))
    return rows


METHODS = {
    "hard_em": {"method": "hard_em", "init": "random", "smoothing": 1.0, "upward": "sum",
                "tol": 0.0},
    "soft_em": {"method": "soft_em", "init": "random", "smoothing": 0.1, "tol": 0.0},
    "gradient": {"method": "gradient", "init": "random", "learning_rate": 0.05,
                 "batch_size": 100, "tol": 0.0},
}


def density_table(iters: int, seed: int) -> list[str]:
    Xtr, Xte, ytr, _yte = digits_data(seed)
    lines = [f"Digits (binarised at 8): {len(Xtr)} train / {len(Xte)} test images, 64 vars",
             "", "| model | method | iters | train LL | test LL | s/iter |",
             "|---|---|---|---|---|---|"]
    for name, build in (("RAT-SPN", ratspn), ("dense", dense)):
        root = build(64, seed)
        base = spnkit.compile(root)
        lines.append(f"| {name}: {base.num_nodes} nodes, {base.weights.size} weights | | | | | |")
        for mname, opts in METHODS.items():
            net = base.copy()
            h = fit(net, Xtr, max_iter=iters, seed=seed, verbose=False, **opts)
            te = float(np.mean(net.log_likelihood(Xte)))
            lines.append(f"| {name} | {mname} | {h.n_iter} | {h.final:.3f} | {te:.3f} | "
                         f"{h.seconds_per_iter:.4f} |")
    for bname, tr, te in baselines(Xtr, ytr, Xte):
        lines.append(f"| {bname} | closed form | - | {tr:.3f} | {te:.3f} | - |")
    return lines


def _best(f, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return min(ts)


def dgsm_timing(n: int, repeat: int) -> list[str]:
    from dgsm_net import build_dgsm_net, random_grids

    root = build_dgsm_net(0)
    net = spnkit.compile(root)
    X = random_grids(n, seed=1)
    lines = [(f"DGSM-size network: {net.num_nodes} nodes, {net.weights.size} weights, "
             f"{n} grids, {numba.get_num_threads()} threads")]

    def one(method_hard: bool) -> float:
        work = net.copy()

        def it():
            st = e_step(work, X, hard=method_hard, upward="sum")
            m_step(work, st, smoothing=1.0)

        it()  # warm-up (numba cache load)
        return _best(it, repeat)

    t_hard = one(True)
    t_soft = one(False)
    t_ll = _best(lambda: net.log_likelihood(X), repeat)
    work = net.copy()
    ll0 = float(np.mean(work.log_likelihood(X)))
    m_step(work, e_step(work, X), smoothing=0.0)
    ll1 = float(np.mean(work.log_likelihood(X)))
    lines += [
        f"- one hard-EM iteration (sum up / max down, E+M): {t_hard:.3f} s",
        f"- one soft-EM iteration (exact expected counts, E+M): {t_soft:.3f} s",
        f"- (for reference: one log-likelihood pass: {t_ll:.3f} s)",
        (f"- soft-EM likelihood check: mean LL {ll0:.3f} -> {ll1:.3f} "
        f"({'PASS' if ll1 >= ll0 - 1e-6 else 'FAIL'}: must not decrease)"),
    ]
    try:
        import spflow

        have = f"SPFlow {getattr(spflow, '__version__', '?')} is importable, but"
    except ImportError:
        have = "SPFlow is not importable and"
    lines.append(f"- {have} the DGSM structure is not built in SPFlow by this script: the "
                 "ratio below is to the issue's quoted SPFlow 1.1 figure (about 6.3 s per EM "
                 "iteration on this network, 2000 samples), not a side-by-side measurement")
    lines.append(f"- ratio to the quoted SPFlow figure: hard {6.3 / t_hard:.1f}x, "
                 f"soft {6.3 / t_soft:.1f}x")
    return lines


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer iterations")
    ap.add_argument("--iters", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dgsm-rows", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-dgsm", action="store_true")
    args = ap.parse_args(argv)
    iters = args.iters or (5 if args.quick else 30)
    for line in density_table(iters, args.seed):
        print(line, flush=True)
    print()
    if not args.skip_dgsm:
        for line in dgsm_timing(args.dgsm_rows, args.repeat):
            print(line, flush=True)


if __name__ == "__main__":
    main()
