"""The big upward passes are compiled once, whatever query calls them (cold compile).

numba types a constant (``True``, ``1``) that one kernel passes to another as a
literal, and compiles the callee again for every combination of literals; the
scaled upward pass costs several seconds per compilation on a cold cache. So the
kernels pass plain values (``bool(True)``, ``np.int64(1)``). Checked on the sources:
with a warm cache the callees are never typed, so their signatures cannot be
inspected in a test. (The float64 log-space pass ``log_up_chunk`` keeps its literal
specialisations: it compiles in ~0.5 s, and the generic one made the fallback of
``node_log_values`` ~5 % slower.)
"""

from __future__ import annotations

import ast
from pathlib import Path

import spnkit

BIG = {"scaled_up_chunk", "scaled_up_row", "tracked_product", "gated_zero_scale",
       "_track_pair", "_track_row"}


def _literal_calls(source: str) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) in BIG:
            for a in node.args:
                if isinstance(a, ast.Constant) and isinstance(a.value, (bool, int)):
                    found.append((node.lineno, node.func.id))
    return found


def test_no_literal_reaches_an_upward_pass_or_its_helpers():
    kernels = Path(spnkit.__file__).parent / "kernels"
    calls = 0
    for f in sorted(kernels.glob("*.py")):
        src = f.read_text()
        calls += sum(src.count(name + "(") for name in BIG)
        assert _literal_calls(src) == [], f.name
    assert calls > 5  # the check saw the call sites


def test_the_check_finds_a_literal():
    assert _literal_calls("scaled_up_chunk(X, True, bool(False), m)") == [(1, "scaled_up_chunk")]
    assert _literal_calls("scaled_up_row(X, bool(True), m)") == []
    assert _literal_calls("tracked_product(n0, g, 1, p)") == [(1, "tracked_product")]
