"""The DGSM estimator: posteriors, completion, generation, novelty, persistence."""

from __future__ import annotations

import numpy as np
import pytest

from spnkit_dgsm import DGSM

from .conftest import CLASSES, SMALL, toy_grid


@pytest.fixture(params=["dense", "mixture"])
def model(request, small_model, mixture_model):
    """Both architectures: the paper's dense views and the default bagged mixture."""
    return small_model if request.param == "dense" else mixture_model


def _log_max_product(root, X) -> np.ndarray:
    """Independent log-space max-product value of the IR at full assignments (rows of X)."""
    from spnkit import Indicator, Product, Sum, topological_order

    X = np.atleast_2d(np.asarray(X, dtype=float))
    val: dict[int, np.ndarray] = {}
    with np.errstate(divide="ignore"):
        for node in topological_order(root):
            if isinstance(node, Indicator):
                col = X[:, node.var]
                v = np.where((col < 0) | (col == node.state), 0.0, -np.inf)
            elif isinstance(node, Product):
                v = np.sum([val[id(c)] for c in node.children], axis=0)
            elif isinstance(node, Sum):
                v = np.max([np.log(w) + val[id(c)] for w, c in zip(node.weights, node.children)],
                           axis=0)
            else:
                raise TypeError(type(node))
            val[id(node)] = v
    return val[id(root)]


def test_posteriors_sum_to_one_and_classify_the_toy_classes(model, toy_data):
    _, (Xt, yt) = toy_data
    proba = model.predict_proba(Xt)
    assert proba.shape == (len(Xt), 4)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, atol=1e-9)
    assert list(model.classes_) == list(CLASSES)
    assert np.mean(model.predict(Xt) == yt) > 0.9


def test_score_samples_is_log_of_the_sum_over_classes(model, toy_data):
    _, (Xt, _) = toy_data
    joint = model.class_log_likelihood(Xt[:5])
    np.testing.assert_allclose(
        model.score_samples(Xt[:5]), np.logaddexp.reduce(joint, axis=1), rtol=1e-6
    )
    proba, log_px = model.classify_and_score(Xt[:5])
    np.testing.assert_allclose(log_px, model.score_samples(Xt[:5]), rtol=1e-6)
    np.testing.assert_allclose(proba, np.exp(joint - log_px[:, None]), atol=1e-9)
    # the network's generic posterior (one upward pass per class value) agrees with the
    # one-pass class likelihoods (the invariant model averages those over its group,
    # tests/dgsm/test_symmetry.py)
    rows = model._rows(Xt[:5])
    one = model._class_ll(Xt[:5])
    np.testing.assert_allclose(
        np.exp(one - np.logaddexp.reduce(one, axis=1)[:, None]),
        model.network_.posterior(rows, model.class_var_), atol=1e-6
    )


def test_completion_changes_only_masked_cells(model, toy_data):
    _, (Xt, _) = toy_data
    masked = Xt.copy()
    masked[:, :, 20:34] = -1
    filled = model.complete(masked)
    keep = masked >= 0
    assert np.array_equal(filled[keep], Xt[keep])
    assert set(np.unique(filled[:, :, 20:34])) <= {0, 1, 2}
    assert np.mean(filled[:, :, 20:34] == Xt[:, :, 20:34]) > 0.7  # chance is about 0.4


def test_completion_matches_brute_force_max_product(model, toy_data):
    _, (Xt, _) = toy_data
    grid = Xt[3].copy()
    cells = [(2, 5), (17, 50)]
    for r, a in cells:
        grid[r, a] = -1
    filled = model.complete(grid[None], method="max")[0]
    root = model.network_.to_ir()
    base = np.r_[grid.reshape(-1), -1].astype(float)  # class missing: the root maxes over it
    candidates = []
    for code in range(9):
        x = base.copy()
        for (r, a), s in zip(cells, (code % 3, code // 3)):
            x[r * 56 + a] = s
        candidates.append(x)
    values = _log_max_product(root, np.array(candidates))
    best = int(np.argmax(values))
    arg = [best % 3, best // 3]
    assert [int(filled[r, a]) for r, a in cells] == arg


def test_generated_grids_are_class_prototypes(model):
    gens = {c: model.generate(c) for c in CLASSES}
    assert all(g.shape == (21, 56) for g in gens.values())
    keys = list(gens)
    for i, a in enumerate(keys):
        for b in keys[i + 1:]:
            assert not np.array_equal(gens[a], gens[b]), (a, b)
    # each prototype is the best grid for its own class among the prototypes
    root = model.network_.to_ir()
    protos = np.array([gens[c].reshape(-1) for c in CLASSES], dtype=float)
    for y, c in enumerate(CLASSES):
        values = _log_max_product(root, np.c_[protos, np.full(len(CLASSES), y)])
        assert values[y] >= values.max() - 1e-9, (c, values)
    with pytest.raises(ValueError, match="unknown class"):
        model.generate("kitchen")


def test_novel_places_score_lower_than_known(model, toy_data):
    _, (Xt, _) = toy_data
    rng = np.random.default_rng(9)
    novel = np.stack([toy_grid("novel", rng) for _ in range(10)])
    assert model.score_samples(novel).mean() < model.score_samples(Xt).mean()


def test_save_load_gives_identical_predictions(model, toy_data, tmp_path):
    _, (Xt, _) = toy_data
    path = tmp_path / "dgsm.spn"
    model.save(path)
    loaded = DGSM.load(path)
    assert loaded.classes_ == model.classes_
    np.testing.assert_array_equal(loaded.predict_proba(Xt), model.predict_proba(Xt))
    np.testing.assert_array_equal(loaded.complete(np.where(Xt > 1, -1, Xt)),
                                  model.complete(np.where(Xt > 1, -1, Xt)))


def test_bad_input_is_rejected_with_clear_errors(model):
    with pytest.raises(ValueError, match=r"shape \(N, 21, 56\)"):
        model.predict(np.zeros((3, 56, 21), dtype=int))
    bad = np.zeros((1, 21, 56), dtype=int)
    bad[0, 4, 7] = 3
    with pytest.raises(ValueError, match=r"\[0, 4, 7\].*got 3"):
        model.predict(bad)
    with pytest.raises(ValueError, match="labels"):
        DGSM(**SMALL).fit(np.zeros((4, 21, 56), dtype=int), ["corridor"] * 3)
    with pytest.raises(RuntimeError, match="not fitted"):
        DGSM().predict(np.zeros((1, 21, 56), dtype=int))


def test_params_round_trip_sklearn_style():
    m = DGSM(views=4, max_iter=3)
    assert m.get_params()["views"] == 4
    m.set_params(max_iter=7)
    assert m.max_iter == 7 and "max_iter=7" in repr(m)
    with pytest.raises(ValueError, match="unknown parameter"):
        m.set_params(bogus=1)


def test_default_structure_gives_each_class_its_own_view_networks(toy_data):
    (X, y), (Xt, _) = toy_data
    model = DGSM(architecture="dense", max_iter=2, refine_iter=1, seed=0).fit(X[::2], y[::2])
    net = model.network_
    root = net.to_ir()
    # below the root: Product([Indicator(Y=c), class block]); collect each block's sums
    blocks = [next(c for c in p.children if c.kind == "sum") for p in root.children]
    from spnkit import topological_order

    sums = [{id(n) for n in topological_order(b) if n.kind == "sum"} for b in blocks]
    for i in range(len(sums)):
        for j in range(i + 1, len(sums)):
            assert not sums[i] & sums[j], "class sub-networks share sum nodes"
    np.testing.assert_allclose(model.predict_proba(Xt[:4]).sum(axis=1), 1.0, atol=1e-9)
    assert model.n_hard_iter_ <= 2 and len(model.history_) == model.n_hard_iter_ + 2


def test_cell_marginals_match_posterior_of_each_cell(model, toy_data):
    _, (Xt, _) = toy_data
    masked = Xt[:2].copy()
    masked[:, :, 10:24] = -1
    marg = model.cell_marginals(masked)
    assert marg.shape == (2, 21, 56, 3)
    np.testing.assert_allclose(marg.sum(axis=-1), 1.0, atol=1e-6)
    base = model.score_samples(masked)
    for r, a in [(0, 10), (5, 17), (20, 23)]:
        for s in range(3):  # P(x_cell = s | e) = P(e, x_cell = s) / P(e): no derivatives
            filled = masked.copy()
            filled[:, r, a] = s
            expect = np.exp(model.score_samples(filled) - base)
            np.testing.assert_allclose(marg[:, r, a, s], expect, atol=1e-4)
    observed = masked >= 0
    assert np.all(marg[observed].max(axis=-1) == 1.0)


def test_a_model_file_from_before_invariance_loads_as_it_was_trained(model, tmp_path):
    """Files written before ``invariant`` existed hold no such parameter; they were
    trained and answered without it, so they load with ``invariant=False``."""
    import spnkit

    path = tmp_path / "old.spn"
    model.save(path)
    net = spnkit.load(path)
    meta = dict(net.metadata["dgsm"])
    meta["params"] = {k: v for k, v in meta["params"].items() if k != "invariant"}
    old = DGSM._from_metadata(net, meta)
    assert old.invariant is False
    assert DGSM.load(path).invariant == model.invariant
