"""spnkit.precompile: kernels compiled in subprocesses before the first query.

The real effect (a cold `spnkit-dgsm reproduce --quick`: 2:33 without it, 1:42 and
1:51 with it, on a 2-core machine) is measured, not tested: compiling the kernels takes most of a minute. These
tests check the mechanics with stand-in subprocesses."""

from __future__ import annotations

import logging

import numpy as np
import pytest

import spnkit as sk
from spnkit import precompile


@pytest.fixture
def cold(monkeypatch):
    monkeypatch.setattr(precompile._numba_config, "CACHE", True)
    monkeypatch.setattr(precompile, "_cache_is_warm", lambda: False)
    yield
    precompile.wait()


def test_unknown_query_names_are_refused():
    with pytest.raises(ValueError, match=r"unknown queries \['nope'\]"):
        precompile.precompile(groups=(("mpe", "nope"),))


def test_a_failing_subprocess_warns_and_the_query_still_runs(cold, monkeypatch, caplog):
    monkeypatch.setattr(precompile, "_WORKER", "import sys; sys.exit(3)")
    precompile.precompile(background=True)
    net = sk.compile(sk.Sum([sk.Indicator(0, 0, 2), sk.Indicator(0, 1, 2)], [0.25, 0.75]))
    with caplog.at_level(logging.WARNING, logger="spnkit.precompile"):
        ll = net.log_likelihood(np.array([[1]]))
    assert ll[0] == pytest.approx(np.log(0.75))
    assert "exit 3" in caplog.text


def test_the_first_query_waits_for_background_compilation(cold, monkeypatch, tmp_path):
    done = tmp_path / "done"
    monkeypatch.setattr(precompile, "_WORKER",
                        f"import time, pathlib; time.sleep(1.0); pathlib.Path({str(done)!r})"
                        ".touch()")
    precompile.precompile(background=True, groups=(("mpe",),))
    assert not done.exists()  # returned before the subprocess finished
    net = sk.compile(sk.Sum([sk.Indicator(0, 0, 2), sk.Indicator(0, 1, 2)], [0.5, 0.5]))
    net.log_likelihood(np.array([[0]]))
    assert done.exists()  # the query ran after the subprocess had finished


def test_nothing_starts_when_the_cache_is_off(monkeypatch, tmp_path):
    ran = tmp_path / "ran"
    monkeypatch.setattr(precompile._numba_config, "CACHE", False)
    monkeypatch.setattr(precompile, "_WORKER", f"import pathlib; pathlib.Path({str(ran)!r}).touch()")
    precompile.precompile()
    precompile.wait()
    assert not ran.exists()
