"""Hostile command lines: outputs checked before any work, one-line errors, same parent rule."""

import os
import stat

import numpy as np
import pytest

import spnkit
from spnkit import Indicator, Sum
from spnkit.cli import main as spnkit_main
from spnkit_dgsm import commands
from spnkit_dgsm.cli import main as dgsm_main


@pytest.fixture
def afile(tmp_path):
    p = tmp_path / "afile"
    p.write_text("not a directory")
    return p


def _no_data(*a, **k):
    raise AssertionError("the command loaded or simulated data before checking its arguments")


def test_train_with_a_file_as_parent_fails_before_training(afile, monkeypatch, capsys):
    monkeypatch.setattr(commands, "_dataset", _no_data)
    rc = dgsm_main(["train", "--out", str(afile / "m.spn")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err == [f"spnkit-dgsm train: error: --out {afile / 'm.spn'}: {afile} is a file, "
                   "not a directory"]


def test_task_without_model_fails_before_simulating(monkeypatch, capsys):
    monkeypatch.setattr(commands, "_dataset", _no_data)
    rc = dgsm_main(["task", "classify"])
    assert rc == 2
    assert capsys.readouterr().err.strip() == (
        "spnkit-dgsm task: error: task dgsm.classify needs --model (train one with "
        "'spnkit-dgsm train')")


@pytest.mark.parametrize("argv", [
    ["data", "simulate", "--out", "{afile}/sim"],
    ["data", "from-map", "m.yaml", "p.csv", "--out", "{afile}/d.npz"],
    ["data", "from-log", "x.log", "--out", "d.npz", "--map-out", "{afile}/map.yaml"],
    ["task", "classify", "--model", "m.spn", "--out", "{afile}/r.json"],
])
def test_every_dgsm_command_checks_outputs_first(argv, afile, monkeypatch, capsys):
    monkeypatch.setattr(commands, "_dataset", _no_data)
    rc = dgsm_main([a.format(afile=afile) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2 and f"{afile} is a file, not a directory" in err
    assert len(err.strip().splitlines()) == 1


def test_text_file_as_data_is_one_clear_line(tmp_path, capsys):
    text = tmp_path / "places.npz"
    text.write_text("x,y,label\n1,2,corridor\n")
    rc = dgsm_main(["data", "show", str(text)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err == (f"spnkit-dgsm data: error: {text}: not a spnkit_dgsm dataset (expected an "
                   "npz archive written by Dataset.save; the file starts with b'x,y,')"
                   .replace("an npz", "an .npz"))


CONFIG = """
[variables.x]
count = 3
states = 2
[[blocks]]
name = "b"
over = "x"
generator = "naive_bayes"
"""


def test_build_dot_and_save_create_parents_the_same_way(tmp_path, afile, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG)
    dot, spn = tmp_path / "nodir" / "x.dot", tmp_path / "other" / "deep" / "x.spn"
    assert spnkit_main(["build", str(cfg), "--dot", str(dot), "--save", str(spn)]) == 0
    assert dot.read_text().startswith("digraph") and spnkit.load(spn).num_vars == 3
    capsys.readouterr()
    rc = spnkit_main(["build", str(cfg), "--save", str(afile / "x.spn")])
    assert rc == 2
    assert capsys.readouterr().err.strip() == (
        f"error: --save {afile / 'x.spn'}: {afile} is a file, not a directory")


def test_saved_files_follow_umask_and_keep_mode(tmp_path):
    net = spnkit.compile(Sum([Indicator(0, 0, 2), Indicator(0, 1, 2)], [0.5, 0.5]))
    old = os.umask(0o027)
    try:
        net.save(tmp_path / "a.spn")
        assert stat.S_IMODE(os.stat(tmp_path / "a.spn").st_mode) == 0o640
    finally:
        os.umask(old)
    os.chmod(tmp_path / "a.spn", 0o604)
    net.save(tmp_path / "a.spn")
    assert stat.S_IMODE(os.stat(tmp_path / "a.spn").st_mode) == 0o604
    np.testing.assert_allclose(spnkit.load(tmp_path / "a.spn").weights, net.weights)
