"""The ``spnkit-dgsm data`` command line."""

import json

import pytest

from spnkit_dgsm.cli import build_parser, main
from spnkit_dgsm.data import Dataset


def test_parser_has_data_commands():
    parser = build_parser()
    args = parser.parse_args(["data", "show", "x.npz", "--index", "3"])
    assert args.index == 3 and callable(args.func)


def test_simulate_show_and_from_map(tmp_path, small_options, capsys):
    opts = {**small_options, "novel_rooms": [["kitchen"]]}
    argv = ["data", "simulate", "--out", str(tmp_path / "sim"), "--floors", "1", "--seed", "4"]
    for k, v in opts.items():
        argv += ["--option", f"{k}={json.dumps(v)}"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "small_office" in out and "simulated in" in out
    figs = sorted(p.name for p in (tmp_path / "sim" / "figures").glob("*.png"))
    assert "floor0.png" in figs and "example_corridor.png" in figs and "example_kitchen.png" in figs
    ds = Dataset.load(tmp_path / "sim" / "dataset.npz")
    assert main(["data", "show", str(tmp_path / "sim" / "dataset.npz"), "--label", "doorway",
                 "--out", str(tmp_path / "door.png")]) == 0
    assert (tmp_path / "door.png").stat().st_size > 1000
    sim = tmp_path / "sim"
    assert main(["data", "from-map", str(sim / "floor0_map.yaml"), str(sim / "floor0_places.csv"),
                 "--out", str(tmp_path / "m.npz")]) == 0
    assert len(Dataset.load(tmp_path / "m.npz")) == len(ds)


def test_cli_errors_are_reported_not_raised(tmp_path, capsys):
    assert main(["data", "show", str(tmp_path / "missing.npz")]) == 2
    assert "not found" in capsys.readouterr().err
    (tmp_path / "empty.log").write_text("# nothing\n")
    assert main(["data", "from-log", str(tmp_path / "empty.log"), "--out",
                 str(tmp_path / "x.npz")]) == 2
    assert "no laser scans" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["data", "simulate"])  # --out is required
    assert exc.value.code == 2 and "--out" in capsys.readouterr().err
