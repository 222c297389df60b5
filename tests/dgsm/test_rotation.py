"""Rotation-invariant construction: valid, normalised, log P(x) invariant under the shift."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import spnkit
from spnkit.dsl import build
from spnkit_dgsm.rotation import fit_tied, shifted_mixture, tie_groups

RINGS, ANGLES = 2, 4


def polar_net(seed: int = 0):
    cfg = {"variables": {"cells": {"count": RINGS * ANGLES, "states": 2}},
           "blocks": [{"name": "grid", "over": "cells",
                       "generator": {"kind": "polar", "rings": RINGS, "angles": ANGLES,
                                     "sums": 2, "leaf_angles": 1}}]}
    return build(cfg, seed=seed).root


def turn(X: np.ndarray, bins: int) -> np.ndarray:
    """Rows of RINGS x ANGLES cells turned by ``bins`` angle bins (cell a <- a + bins)."""
    g = X.reshape(len(X), RINGS, ANGLES)
    return np.roll(g, -bins, axis=2).reshape(len(X), -1)


ALL = np.array(list(itertools.product((0, 1), repeat=RINGS * ANGLES)), dtype=np.float64)


@pytest.mark.parametrize("shifts", [2, 4])
def test_shifted_mixture_is_valid_normalised_and_invariant_after_tied_training(shifts):
    root = shifted_mixture(polar_net(), RINGS, ANGLES, shifts)
    spnkit.validate(root)
    net = spnkit.compile(root)
    ties = tie_groups(net, ["rot"], shifts)
    rng = np.random.default_rng(0)
    data = (rng.random((200, RINGS * ANGLES)) < np.linspace(0.1, 0.9, RINGS * ANGLES))
    for method in ("hard_em", "soft_em"):
        fit_tied(net, data.astype(float), ties, method, max_iter=5, smoothing=0.5,
                 init="random", seed=1)
        ll = net.log_likelihood(ALL, method="log")  # float64 (the default pass is float32)
        assert np.exp(ll).sum() == pytest.approx(1.0, abs=1e-12)
        step = ANGLES // shifts
        np.testing.assert_allclose(net.log_likelihood(turn(ALL, step), method="log"), ll,
                                   rtol=0, atol=1e-12)
        # the data are not rotation invariant, so neither is ll under a smaller turn
        if step > 1:
            assert np.max(np.abs(net.log_likelihood(turn(ALL, 1), method="log") - ll)) > 1e-3


def test_untied_training_breaks_the_invariance():
    """The test above can fail: the same network trained without ties is not invariant."""
    net = spnkit.compile(shifted_mixture(polar_net(), RINGS, ANGLES, 4))
    rng = np.random.default_rng(0)
    data = (rng.random((200, RINGS * ANGLES)) < np.linspace(0.1, 0.9, RINGS * ANGLES))
    net.fit(data.astype(float), method="soft_em", max_iter=5, smoothing=0.5, init="random",
            seed=1, verbose=False)
    ll = net.log_likelihood(ALL, method="log")
    assert np.max(np.abs(net.log_likelihood(turn(ALL, 1), method="log") - ll)) > 1e-3


def test_shifts_must_divide_the_angles():
    with pytest.raises(ValueError, match="shifts: expected a divisor of angles = 4, got 3"):
        shifted_mixture(polar_net(), RINGS, ANGLES, 3)


def test_rotation_invariant_dgsm_keeps_the_class_root_and_is_invariant_per_class():
    from spnkit_dgsm.rotation import rotation_invariant_dgsm
    from spnkit_dgsm.structure import build_dgsm_network

    cfg = {"variables": {"cells": {"count": RINGS * ANGLES, "states": 2}},
           "blocks": [{"name": "views", "over": "cells", "per_class": True,
                       "generator": {"kind": "polar", "rings": RINGS, "angles": ANGLES,
                                     "sums": 2, "leaf_angles": 1}}],
           "root": {"kind": "class_sum", "over": "views", "var": "y", "classes": 2}}
    dn = build_dgsm_network(2, ("a", "b"), config=cfg, seed=0)
    rot, ties = rotation_invariant_dgsm(dn, shifts=2, rings=RINGS, angles=ANGLES)
    net = rot.network
    rng = np.random.default_rng(1)
    X = np.zeros((120, RINGS * ANGLES + 1))
    X[:, -1] = rng.integers(0, 2, 120)
    X[:, :-1] = rng.random((120, RINGS * ANGLES)) < np.where(X[:, -1:] == 1, 0.8, 0.2)
    fit_tied(net, X, ties, "hard_em", max_iter=4, smoothing=0.5, init="random", seed=0)
    rot.set_class_prior(net, np.array([0.3, 0.7]))
    for c in (0, 1):
        rows = np.column_stack([ALL, np.full(len(ALL), c)])
        turned = np.column_stack([turn(ALL, ANGLES // 2), np.full(len(ALL), c)])
        ll = net.log_likelihood(rows, method="log")
        np.testing.assert_allclose(net.log_likelihood(turned, method="log"), ll, atol=1e-12,
                                   rtol=0)
        assert np.exp(ll).sum() == pytest.approx([0.3, 0.7][c], abs=1e-12)
