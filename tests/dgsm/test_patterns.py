"""Local patterns (spnkit_dgsm.patterns) in the bagged mixture, against independent truths:
enumeration of a small network, the written-out closed form, spnkit's own soft EM."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import spnkit
from spnkit_dgsm.mixture import (
    MemberParams,
    MixtureOptions,
    build_mixture_network,
    fit_member,
    one_hot,
)
from spnkit_dgsm.patterns import (
    PatternParams,
    check_patches,
    pattern_em_step,
    ring_patches,
)

N_CELLS, N_STATES, N_CLASSES, K, J = 5, 3, 2, 2, 2
PATCHES = (np.array([0, 1]), np.array([3]))  # cells 2 and 4 stay per-cell factors
OUTER = np.array([2, 4])


def _random_member(rng, scope="member"):
    theta = rng.dirichlet(np.ones(N_STATES), size=(K, N_CELLS))
    lead = (K, J) if scope == "component" else (J,)
    phi = tuple(np.log(rng.dirichlet(np.ones(N_STATES), size=lead + (len(p),)))
                for p in PATCHES)
    rho = np.log(rng.dirichlet(np.ones(J), size=(K, len(PATCHES))))
    return MemberParams(np.log(rng.dirichlet(np.ones(K))), np.log(theta), [], None,
                        PatternParams(PATCHES, phi, rho, scope))


def _phi(pats, g, k):
    """Component k's patterns of patch g, (J, cells, S), whoever owns them."""
    return pats.log_phi[g][k] if pats.scope == "component" else pats.log_phi[g]


def _closed_form(ens, prior, x, y):
    total = 0.0
    for mem in ens[y]:
        pats = mem.patterns
        for k in range(K):
            p = np.exp(mem.log_weights[k]) * np.prod([np.exp(mem.log_theta[k, v, x[v]])
                                                      for v in OUTER if x[v] >= 0])
            for g, cells in enumerate(pats.patches):
                p *= sum(np.exp(pats.log_rho[k, g, j]) * np.prod(
                    [np.exp(_phi(pats, g, k)[j, i, x[v]]) for i, v in enumerate(cells)
                     if x[v] >= 0]) for j in range(J))
            total += p / len(ens[y])
    return np.log(prior[y] * total)


@pytest.mark.parametrize("scope", ["member", "component"])
def test_pattern_network_is_valid_normalised_and_matches_the_closed_form(scope):
    rng = np.random.default_rng(0)
    members = [[_random_member(rng, scope) for _ in range(2)] for _ in range(N_CLASSES)]
    prior = np.array([0.4, 0.6])
    net = build_mixture_network(members, prior, n_cells=N_CELLS, n_states=N_STATES)
    spnkit.validate(net.to_ir())
    rows = np.array([list(x) + [y] for x in itertools.product(range(N_STATES), repeat=N_CELLS)
                     for y in range(N_CLASSES)], dtype=float)
    ll = net.log_likelihood(rows)
    assert np.exp(ll).sum() == pytest.approx(1.0, abs=1e-6)
    expect = [_closed_form(members, prior, r[:N_CELLS].astype(int), int(r[-1])) for r in rows]
    np.testing.assert_allclose(ll, expect, rtol=1e-6)
    x = rows[5:6].copy()
    x[0, [0, 2]] = -1  # a patch cell and an outer cell missing: summed out
    assert net.log_likelihood(x)[0] == pytest.approx(
        _closed_form(members, prior, x[0, :N_CELLS].astype(int), int(x[0, -1])), rel=1e-6)


@pytest.mark.parametrize("scope", ["member", "component"])
def test_pattern_em_step_equals_spnkit_soft_em_on_the_assembled_network(scope):
    rng = np.random.default_rng(1)
    members = [[_random_member(rng, scope)] for _ in range(N_CLASSES)]
    net = build_mixture_network(members, np.array([0.5, 0.5]), n_cells=N_CELLS,
                                n_states=N_STATES)
    grids = rng.integers(0, N_STATES, size=(40, N_CELLS))
    grids[3, 0] = grids[7, 4] = -1  # missing cells: expected counts from the posterior
    y = np.arange(40) % N_CLASSES
    net.fit(np.c_[grids, y].astype(float), method="soft_em", max_iter=1, smoothing=0.5,
            init=None)
    root = net.to_ir()
    for c in range(N_CLASSES):
        mem = members[c][0]
        start = (mem.log_weights, mem.log_theta[:, OUTER], mem.patterns.log_phi,
                 mem.patterns.log_rho)
        (lw, lto, lphi, lrho), _ = pattern_em_step(one_hot(grids[y == c]), start, PATCHES,
                                                   0.5, N_STATES, scope)
        got = PatternParams(PATCHES, lphi, lrho, scope)
        mix = next(ch for ch in root.children[c].children if ch.kind == "sum")
        np.testing.assert_allclose(mix.weights, np.exp(lw), rtol=1e-5)
        for k, comp in enumerate(mix.children):
            outer, patch_sums = comp.children[:len(OUTER)], comp.children[len(OUTER):]
            np.testing.assert_allclose([s.weights for s in outer], np.exp(lto[k]), rtol=1e-5)
            for g, ps in enumerate(patch_sums):
                np.testing.assert_allclose(ps.weights, np.exp(lrho[k, g]), rtol=1e-5)
                for j, prod in enumerate(ps.children):
                    np.testing.assert_allclose([s.weights for s in prod.children],
                                               np.exp(_phi(got, g, k)[j]), rtol=1e-5)


@pytest.mark.parametrize("scope", ["member", "component"])
def test_fit_member_with_patterns_recovers_a_known_mixture(scope):
    """Two components; cells 0-1 copy one hidden pattern per row (a patch models that
    joint), whose odds depend on the component; cells 2-7 follow the component."""
    rng = np.random.default_rng(2)
    z = rng.random(1500) < 0.3
    pat = np.where(rng.random(1500) < np.where(z, 0.8, 0.2), 0, 2)
    outer = np.where(rng.random((1500, 6)) < 0.95, z[:, None], ~z[:, None]).astype(int)
    grids = np.c_[pat, pat, outer]
    opts = MixtureOptions(components=2, patterns=2, patches=((0, 1),), smoothing=0.1,
                          max_iter=200, tol=1e-9,  # no early stop near the symmetric start
                          pattern_scope=scope)
    fit = fit_member(one_hot(grids), opts, np.random.default_rng(0))
    k1 = int(np.argmax(np.exp(fit.log_theta[:, 2, 1])))  # the component of z = 1
    assert np.exp(fit.log_weights[k1]) == pytest.approx(0.3, abs=0.05)
    # the component's marginal of cell 0 under its pattern weights
    np.testing.assert_allclose(np.exp(fit.log_theta[k1, 0, [0, 2]]), [0.8, 0.2], atol=0.06)
    np.testing.assert_allclose(np.exp(fit.log_theta[1 - k1, 0, [0, 2]]), [0.2, 0.8], atol=0.06)
    # and the two patterns are the two joint states of the patch
    phi = np.exp(_phi(fit.patterns, 0, k1))  # (J, 2 cells, S)
    assert sorted(np.argmax(phi[:, 0], axis=1)) == [0, 2]
    assert np.all(np.argmax(phi[:, 0], axis=1) == np.argmax(phi[:, 1], axis=1))


def test_patches_and_options_are_checked():
    assert len(ring_patches()) == 21 and len(ring_patches(((0, 2),), 56)) == 1
    cells = np.concatenate(ring_patches(((0, 2),), 8))
    assert sorted(cells) == list(range(2 * 56))
    with pytest.raises(ValueError, match="divisor of 56"):
        ring_patches(sector_bins=5)
    with pytest.raises(ValueError, match="band"):
        ring_patches(((3, 3),))
    with pytest.raises(ValueError, match="disjoint"):
        check_patches(((0, 1), (1, 2)), 4)
    with pytest.raises(ValueError, match="cell 0 is in another patch or twice"):
        check_patches(((0, 0),), 4)
    with pytest.raises(ValueError, match=r"cells in \[0, 4\)"):
        check_patches(((0, 4),), 4)
    with pytest.raises(ValueError, match="expected patches"):
        MixtureOptions(patterns=4).check()
    with pytest.raises(ValueError, match="subspace=1"):
        MixtureOptions(patterns=4, patches=((0,),), subspace=0.5).check()
    with pytest.raises(ValueError, match="patterns: expected an integer"):
        MixtureOptions(patterns=-1).check()
    with pytest.raises(ValueError, match="pattern_scope: expected one of"):
        MixtureOptions(pattern_scope="class").check()
