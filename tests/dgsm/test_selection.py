"""The development-building record (spnkit_dgsm.selection) matches the code it describes."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from spnkit_dgsm import DGSM
from spnkit_dgsm.selection import DEV_SELECTION, selection_table

ROOT = Path(__file__).resolve().parents[2]


def _select_dgsm():
    spec = importlib.util.spec_from_file_location("select_dgsm",
                                                  ROOT / "benchmarks" / "select_dgsm.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_default_row_is_what_dgsm_builds_by_default():
    mod = _select_dgsm()
    defaults = [r for r in DEV_SELECTION if r.decision == "**default**"]
    assert len(defaults) == 1
    params = mod.variant_params(defaults[0].variant)
    got = DGSM().get_params()
    assert params.pop("architecture") == "mixture" and got["architecture"] is None  # auto
    for k, v in params.items():
        assert got[k] == v, (k, got[k], v)
    # and the default's augmentation is the one the benchmark assumes for mixKxM
    assert tuple(got["augment_shifts"]) == (28,) and got["augment_mirror"] is True
    assert got["mixture_subspace"] == 1.0


def test_every_recorded_variant_can_be_rerun_and_the_table_has_every_row():
    mod = _select_dgsm()
    for r in DEV_SELECTION:
        mod.variant_params(r.variant)  # raises SystemExit on an unknown name
    rows = selection_table()
    assert [r[0] for r in rows[1:]] == [r.variant for r in DEV_SELECTION]


def test_development_seeds_exclude_the_evaluation_building():
    import pytest

    mod = _select_dgsm()
    assert mod.parse_seeds("1,2, 3") == [1, 2, 3]
    for bad in ("0", "1,0", "", "one"):
        with pytest.raises(SystemExit):
            mod.parse_seeds(bad)


def test_margins_take_each_buildings_best_baseline():
    from spnkit_dgsm.selection import MarginRow, margin_table

    mod = _select_dgsm()
    per_seed = {1: [{"cls": 86.0}, {"cls": 88.0}], 2: [{"cls": 84.0}]}
    baselines = {1: {"svm": 85.0, "mlp": 86.5}, 2: {"svm": 84.5, "mlp": 80.0}}
    rows = mod.margin_rows(per_seed, baselines)
    assert rows == [MarginRow(1, "mlp", 86.5, 87.0), MarginRow(2, "svm", 84.5, 84.0)]
    table = margin_table(rows)
    assert table[1] == ["1", "mlp", "86.5", "87.0", "+0.5"]
    assert table[2] == ["2", "svm", "84.5", "84.0", "-0.5"]
    assert table[3] == ["mean", "", "", "", "+0.0"]


def test_margin_record_is_rendered_with_its_mean():
    from spnkit_dgsm.selection import DEV_MARGINS, margin_table

    rows = margin_table()
    assert [int(r[0]) for r in rows[1:-1]] == [m.seed for m in DEV_MARGINS]
    assert 0 not in [m.seed for m in DEV_MARGINS]  # never the evaluation building
    # row 1: 87.5 - 84.5; the mean of (+3.0, +2.1, +1.4, +2.4, +1.9) is +2.16
    assert rows[1][-1] == "+3.0" and rows[-1] == ["mean", "", "", "", "+2.2"]
