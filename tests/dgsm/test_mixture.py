"""The bagged-mixture DGSM network (spnkit_dgsm.mixture) against independent truths."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import spnkit
from spnkit_dgsm.mixture import (
    MemberParams,
    MixtureOptions,
    build_mixture_network,
    em_step,
    fit_member,
    missing_cells,
    one_hot,
)

N_CELLS, N_STATES, N_CLASSES = 4, 3, 2


def _random_members(rng, members=2, k=2, subspace=False):
    """Random parameters; ``subspace``: each member's components cover a random part of
    the cells (the first member none of them) and share one distribution elsewhere."""
    out = []
    for _ in range(N_CLASSES):
        ens = []
        for m in range(members):
            theta = rng.dirichlet(np.ones(N_STATES), size=(k, N_CELLS))
            w = rng.dirichlet(np.ones(k))
            cells = None
            if subspace:
                cells = rng.random(N_CELLS) < 0.5 if m else np.zeros(N_CELLS, bool)
                theta[:, ~cells] = theta[0, ~cells]
            ens.append(MemberParams(np.log(w), np.log(theta), [], cells))
        out.append(ens)
    return out


def _closed_form(members, prior, x, y):
    """log P(x, y) written out: prior * mean over members of sum_k w_k prod_v theta."""
    total = 0.0
    for mem in members[y]:
        for k in range(len(mem.log_weights)):
            p = np.exp(mem.log_weights[k])
            for v in range(N_CELLS):
                if x[v] >= 0:
                    p *= np.exp(mem.log_theta[k, v, x[v]])
            total += p / len(members[y])
    return np.log(prior[y] * total)


@pytest.mark.parametrize("subspace", [False, True])
def test_network_is_valid_normalised_and_matches_the_closed_form(subspace):
    rng = np.random.default_rng(0)
    members, prior = _random_members(rng, members=3, subspace=subspace), np.array([0.3, 0.7])
    net = build_mixture_network(members, prior, n_cells=N_CELLS, n_states=N_STATES)
    spnkit.validate(net.to_ir())  # built without the generic check: check it here
    rows = np.array([list(x) + [y] for x in itertools.product(range(N_STATES), repeat=N_CELLS)
                     for y in range(N_CLASSES)], dtype=float)
    ll = net.log_likelihood(rows)
    assert np.exp(ll).sum() == pytest.approx(1.0, abs=1e-6)  # the float32 path's bound
    expect = [_closed_form(members, prior, r[:N_CELLS].astype(int), int(r[-1])) for r in rows]
    np.testing.assert_allclose(ll, expect, rtol=1e-6)
    # a missing cell is summed out, the class too
    x = rows[:1].copy()
    x[0, 1], x[0, -1] = -1, -1
    full = [r for r in rows if np.all(np.delete(r[:N_CELLS], 1) == np.delete(x[0, :N_CELLS], 1))]
    assert net.log_likelihood(x)[0] == pytest.approx(
        np.log(np.exp(net.log_likelihood(np.array(full))).sum()), rel=1e-6)


def test_em_step_equals_spnkit_soft_em_on_the_assembled_network():
    """One matrix-product EM step == one CompiledSPN.fit(method="soft_em") step."""
    rng = np.random.default_rng(1)
    members, prior = _random_members(rng, members=1, k=2), np.array([0.5, 0.5])
    net = build_mixture_network(members, prior, n_cells=N_CELLS, n_states=N_STATES)
    grids = rng.integers(0, N_STATES, size=(30, N_CELLS))
    grids[3, 2] = -1  # a missing cell: expected counts from the component's posterior
    y = np.arange(30) % N_CLASSES
    net.fit(np.c_[grids, y].astype(float), method="soft_em", max_iter=1, smoothing=0.5,
            init=None)
    root = net.to_ir()
    for c in range(N_CLASSES):
        X = one_hot(grids[y == c], N_STATES)
        mem = members[c][0]
        lw, lt, _ = em_step(X, mem.log_weights, mem.log_theta, 0.5,
                            missing_cells(X, N_STATES))
        mix = next(ch for ch in root.children[c].children if ch.kind == "sum")
        np.testing.assert_allclose(mix.weights, np.exp(lw), rtol=1e-5)
        for k, comp in enumerate(mix.children):
            got = np.array([s.weights for s in comp.children])
            np.testing.assert_allclose(got, np.exp(lt[k]), rtol=1e-5)


def test_subspace_member_em_equals_spnkit_soft_em():
    """A random-subspace member's fit: its components' cells follow one spnkit soft-EM
    step on the member's network; its shared cells are the factorised fit, counted by
    hand."""
    rng = np.random.default_rng(4)
    grids = rng.integers(0, N_STATES, size=(40, N_CELLS))
    y = np.arange(40) % N_CLASSES
    opts = MixtureOptions(components=2, smoothing=0.5, max_iter=1, subspace=0.5)
    members = [[fit_member(one_hot(grids[y == c]), opts, np.random.default_rng(c))]
               for c in range(N_CLASSES)]
    start = [[MemberParams(m.log_weights, m.log_theta, [], m.cells) for m in ens]
             for ens in members]
    net = build_mixture_network(start, np.array([0.5, 0.5]), n_cells=N_CELLS,
                                n_states=N_STATES)
    net.fit(np.c_[grids, y].astype(float), method="soft_em", max_iter=1, smoothing=0.5,
            init=None)
    root = net.to_ir()
    for c in range(N_CLASSES):
        mem, rows = members[c][0], grids[y == c]
        assert mem.cells is not None and 0 < mem.cells.sum() < N_CELLS, "draw a mixed mask"
        member = root.children[c].children[1].children[0]  # class -> mixture -> member
        comp_sum, shared = member.children[0], member.children[1:]
        for v, s in zip(np.flatnonzero(~mem.cells), shared):
            counts = np.bincount(rows[:, v], minlength=N_STATES) + 0.5
            np.testing.assert_allclose(np.exp(mem.log_theta[:, v]),
                                       np.tile(counts / counts.sum(), (2, 1)), rtol=1e-6)
            # spnkit's step: every row flows through a shared sum once
            np.testing.assert_allclose(s.weights, counts / counts.sum(), rtol=1e-5)
        X = one_hot(rows, N_STATES)
        lw, lt, _ = em_step(X, mem.log_weights, mem.log_theta, 0.5, missing_cells(X, N_STATES))
        np.testing.assert_allclose(comp_sum.weights, np.exp(lw), rtol=1e-5)
        for k, comp in enumerate(comp_sum.children):
            got = np.array([s.weights for s in comp.children])
            np.testing.assert_allclose(got, np.exp(lt[k, mem.cells]), rtol=1e-5)


def test_fit_member_recovers_a_known_mixture():
    rng = np.random.default_rng(2)
    theta = np.array([[[0.9, 0.05, 0.05]] * 6, [[0.05, 0.05, 0.9]] * 6])  # (2, 6, 3)
    z = rng.random(600) < 0.3
    grids = np.array([[rng.choice(3, p=theta[int(zi), v]) for v in range(6)] for zi in z])
    fit = fit_member(one_hot(grids), MixtureOptions(components=2, smoothing=0.1, max_iter=100),
                     np.random.default_rng(0))
    order = np.argsort(np.exp(fit.log_theta[:, 0, 0]))[::-1]  # component of state 0 first
    np.testing.assert_allclose(np.exp(fit.log_weights[order]), [0.7, 0.3], atol=0.05)
    np.testing.assert_allclose(np.exp(fit.log_theta[order]), theta, atol=0.05)


def test_bad_options_are_rejected():
    for bad in ({"members": 0}, {"components": 1.5}, {"smoothing": 0.0}, {"max_iter": -1},
                {"subspace": 0.0}, {"subspace": 1.5}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            MixtureOptions(**bad).check()


@pytest.mark.parametrize("patterns", [0, 2])
def test_threaded_ensemble_fit_equals_the_serial_one(monkeypatch, patterns):
    from spnkit_dgsm import mixture
    from spnkit_dgsm.patterns import ring_patches

    rng = np.random.default_rng(4)
    grids = rng.integers(-1, 3, size=(60, 21, 56))
    y = np.repeat([0, 1], 30)
    opts = MixtureOptions(members=3, components=2, max_iter=4, patterns=patterns,
                          patches=ring_patches() if patterns else (),
                          pattern_scope="component")
    fits = {}
    for cpus in (1, 3):
        monkeypatch.setattr(mixture, "_cpus", lambda cpus=cpus: cpus)
        fits[cpus] = mixture.fit_mixture_ensemble(grids, y, 2, opts, seed=5)
    for a, b in zip(itertools.chain(*fits[1]), itertools.chain(*fits[3])):
        assert np.array_equal(a.log_theta, b.log_theta) and a.history == b.history
    # the members differ from each other (each has its own seed)
    assert not np.array_equal(fits[1][0][0].log_theta, fits[1][0][1].log_theta)
