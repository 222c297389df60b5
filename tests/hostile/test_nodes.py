"""Hostile node arguments: indices that would allocate huge scope masks are refused."""

import pytest

from spnkit import Bernoulli, Categorical, Indicator, InvalidStructureError
from spnkit.limits import set_limits

from ._cap import run_capped


def test_huge_variable_index_refused_under_memory_cap():
    proc = run_capped("""
    from spnkit import Indicator, InvalidStructureError
    try:
        Indicator(10**12, 0)
    except InvalidStructureError as e:
        print("REFUSED", e)
    """, cap_mb=1000)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "REFUSED variable index 1,000,000,000,000" in proc.stdout
    assert "max_variables = 1,048,576" in proc.stdout and "set_limits" in proc.stdout


@pytest.mark.parametrize("make", [
    lambda: Categorical(10**12, [0.5, 0.5]),
    lambda: Bernoulli(2**40, 0.5),
    lambda: Indicator(0, 10**12),
    lambda: Indicator(0, 1, 10**9),
])
def test_huge_indices_refused(make):
    with pytest.raises(InvalidStructureError, match="over the limit max_(variables|states)"):
        make()


def test_limits_can_be_raised():
    with pytest.raises(InvalidStructureError):
        Indicator(1 << 20, 0)
    with set_limits(max_variables=(1 << 20) + 1):
        assert Indicator(1 << 20, 0).var == 1 << 20
    with pytest.raises(InvalidStructureError):
        Indicator(1 << 20, 0)
