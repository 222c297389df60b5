"""Checkpoints: a crash at any write leaves a checkpoint that resumes to the uninterrupted run."""

import os
import shutil

import numpy as np
import pytest

from spnkit import Categorical, Product, Sum, compile
from spnkit.learn import fit


class Crash(BaseException):
    """The process dies here (not an Exception: nothing may catch it)."""


def _net():
    comps = [Product([Categorical(0, [0.5, 0.5]), Categorical(1, [0.3, 0.7])]),
             Product([Categorical(0, [0.8, 0.2]), Categorical(1, [0.6, 0.4])])]
    return compile(Sum(comps, [0.5, 0.5]))


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    return rng.integers(0, 2, size=(200, 2))


KW = {"max_iter": 6, "tol": 0.0, "seed": 3, "smoothing": 0.1, "init": "random"}


@pytest.mark.parametrize("crash_at", [1, 2, 3, 4, 5])
def test_crash_during_any_checkpoint_write_resumes_exactly(data, tmp_path, monkeypatch,
                                                           crash_at):
    full = _net()
    fit(full, data, "soft_em", **KW)
    ck = tmp_path / "ck"
    fit(_net(), data, "soft_em", checkpoint=str(ck),
        callbacks=[lambda info: info.iteration == 3], **KW)

    calls = {"n": 0}
    real_replace = os.replace

    def dying_replace(src, dst):
        calls["n"] += 1
        if calls["n"] == crash_at:
            raise Crash(f"killed before replacing {dst}")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", dying_replace)
    with pytest.raises(Crash):
        fit(_net(), data, "soft_em", checkpoint=str(ck), resume=True, **KW)
    monkeypatch.setattr(os, "replace", real_replace)
    assert not [p for p in os.listdir(ck) if p.endswith(".tmp")]  # no temporary left behind

    resumed = _net()
    h = fit(resumed, data, "soft_em", checkpoint=str(ck), resume=True, **KW)
    assert h.n_iter == 6
    np.testing.assert_allclose(resumed.weights, full.weights, rtol=0, atol=1e-12)
    shutil.rmtree(ck)


def test_corrupt_checkpoint_is_a_clear_error(data, tmp_path):
    ck = tmp_path / "ck"
    fit(_net(), data, "soft_em", checkpoint=str(ck), **{**KW, "max_iter": 2})
    (ck / "state.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(ValueError, match=r"checkpoint .*ck.*unreadable"):
        fit(_net(), data, "soft_em", resume=str(ck), **KW)
