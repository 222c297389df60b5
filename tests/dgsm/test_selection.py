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
