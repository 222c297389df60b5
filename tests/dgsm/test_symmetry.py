"""The exactly invariant DGSM (``invariant=True``, spnkit_dgsm.symmetry)."""

from __future__ import annotations

import numpy as np
import pytest

import spnkit
from spnkit.structure.nodes import Indicator, Product, Sum, topological_order
from spnkit_dgsm import DGSM
from spnkit_dgsm.geometry import N_ANGLES, N_CELLS, N_RINGS
from spnkit_dgsm.model import _augment
from spnkit_dgsm.symmetry import apply, canonical_augment, group, invert

G4 = group((28,), True)


def _source_bin(a: int, t) -> int:
    """The angle bin that ``apply(x, t)`` reads at bin ``a``, from the definitions:
    ``np.roll(x, s)[a] = x[a - s]``, then the mirror reads bin ``55 - a``."""
    s, mirrored = t
    return ((N_ANGLES - 1 - a) - s) % N_ANGLES if mirrored else (a - s) % N_ANGLES


def _moved(X):
    rng = np.random.default_rng(0)
    return np.stack([apply(x, G4[i]) for x, i in zip(X, rng.integers(len(G4), size=len(X)))])


def test_group_elements_inverses_and_bad_shifts():
    assert len(G4) == 4 and G4[0] == (0, False)
    assert len(group((14, 28, 42), False)) == 4
    x = np.random.default_rng(1).integers(-1, 3, size=(3, N_RINGS, N_ANGLES))
    for t in G4:
        assert np.array_equal(invert(apply(x, t), t), x)
        for a in (0, 5, 55):
            assert np.array_equal(apply(x, t)[:, :, a], x[:, :, _source_bin(a, t)])
    # closed: every composition is again an element
    for t in G4:
        for u in G4:
            assert any(np.array_equal(apply(apply(x, t), u), apply(x, v)) for v in G4)
    with pytest.raises(ValueError, match="form a group"):
        group((1, -1), True)
    with pytest.raises(ValueError, match="form a group"):
        DGSM(invariant=True, augment_shifts=(1,)).fit(np.zeros((4, N_RINGS, N_ANGLES)),
                                                       ["a", "a", "b", "b"])


def test_canonical_augment_does_not_depend_on_which_copy_is_given():
    rng = np.random.default_rng(2)
    X = rng.integers(-1, 3, size=(7, N_RINGS, N_ANGLES))
    y = np.arange(7.0)
    A, ya = canonical_augment(X, y, G4)
    B, yb = canonical_augment(_moved(X), y, G4)
    assert np.array_equal(A, B) and np.array_equal(ya, yb)
    # the same rows as the plain augmentation, grid by grid, only in another order
    P, yp = _augment(X, y, (28,), True)
    for i in range(len(X)):
        mine = sorted(r.tobytes() for r in A[ya == i])
        plain = sorted(r.tobytes() for r in P[yp == i])
        assert mine == plain


def _explicit_group_spn(net):
    """The tied-copies SPN written out: the root over |G| copies of the network whose
    leaf on cell (r, a) reads cell (r, source bin of a), weights 1/|G|."""
    root = net.to_ir()
    order = topological_order(root)
    copies = []
    for t in G4:
        new = {}
        for n in order:
            if isinstance(n, Indicator):
                if n.var < N_CELLS:
                    r, a = divmod(n.var, N_ANGLES)
                    n2 = Indicator(r * N_ANGLES + _source_bin(a, t), n.state, n.num_states)
                else:
                    n2 = n
            elif isinstance(n, Sum):
                n2 = Sum([new[id(c)] for c in n.children], n.weights)
            else:
                n2 = Product([new[id(c)] for c in n.children])
            new[id(n)] = n2
        copies.append(new[id(root)])
    return spnkit.compile(Sum(copies, [1.0 / len(G4)] * len(G4)))


def test_invariant_model_is_the_explicit_tied_copies_spn_and_the_same_in_every_frame(toy_data):
    (X, y), (Xt, _) = toy_data
    opts = {"members": 1, "components": 2, "mixture_iter": 4, "seed": 3, "invariant": True}
    m = DGSM(**opts).fit(X, y)
    joint = m.class_log_likelihood(Xt)
    # independent truth: the written-out SPN, one class at a time
    big = _explicit_group_spn(m.network_)
    for c in range(len(m.classes_)):
        rows = np.c_[Xt.reshape(len(Xt), -1), np.full(len(Xt), c)].astype(np.float64)
        np.testing.assert_allclose(joint[:, c], big.log_likelihood(rows), rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(m.score_samples(Xt), np.logaddexp.reduce(joint, axis=1),
                               rtol=1e-9)
    # every query is the same in every frame, and a model fitted in turned frames is the same
    turned = DGSM(**opts).fit(_moved(X), y)
    masked = Xt.copy()
    masked[:, :, 20:34] = -1
    for t in G4:
        np.testing.assert_allclose(m.class_log_likelihood(apply(Xt, t)), joint, rtol=1e-12)
        np.testing.assert_allclose(turned.class_log_likelihood(apply(Xt, t)), joint, rtol=1e-12)
        for method in ("marginals", "max", "sum"):
            assert np.array_equal(m.complete(apply(masked, t), method=method),
                                  apply(m.complete(masked, method=method), t)), (t, method)
        moved = np.moveaxis(apply(np.moveaxis(m.cell_marginals(masked), -1, 1), t), 1, -1)
        np.testing.assert_allclose(m.cell_marginals(apply(masked, t)), moved, atol=1e-9)


def test_invariant_marginals_are_the_mixture_over_frames(toy_data):
    (X, y), (Xt, _) = toy_data
    m = DGSM(members=1, components=2, mixture_iter=3, seed=1, invariant=True).fit(X, y)
    masked = Xt[:4].copy()
    masked[:, :3, :] = -1
    marg = m.cell_marginals(masked)
    np.testing.assert_allclose(marg.sum(axis=-1), 1.0, atol=1e-9)
    # brute force on one missing cell: P_G(x_c = s | e) from the group likelihoods
    r, a = 1, 7
    for s in range(3):
        filled = masked.copy()
        filled[:, r, a] = s
        num = m.score_samples(filled)
        den = m.score_samples(masked)
        np.testing.assert_allclose(marg[:, r, a, s], np.exp(num - den), rtol=1e-6)
