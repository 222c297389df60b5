"""The spnkit CLI: info and validate on good, invalid and corrupt model files."""

import io
import json
import zipfile

import numpy as np

import spnkit as sk
from spnkit.cli import build_parser, main


def _model(tmp_path):
    a = sk.Sum([sk.Indicator(0, s, 3) for s in range(3)], [0.2, 0.3, 0.5])
    b = sk.Sum([sk.Indicator(1, s, 3) for s in range(3)], [0.6, 0.3, 0.1])
    net = sk.compile(sk.Product([a, b]))
    p = tmp_path / "m.spn"
    net.save(p, metadata={"classes": ["a"]})
    return p


def test_info_prints_counts(tmp_path, capsys):
    p = _model(tmp_path)
    assert main(["info", str(p)]) == 0
    out = capsys.readouterr().out
    assert "nodes:      9 (2 sums, 1 products, 6 leaves)" in out
    assert "edges:      8" in out
    assert "parameters: 6" in out
    assert "depth:      2" in out
    assert "valid:      yes" in out


def test_info_json(tmp_path, capsys):
    p = _model(tmp_path)
    assert main(["info", str(p), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["num_nodes"] == 9 and d["num_params"] == 6 and d["metadata"] == {"classes": ["a"]}


def test_validate_good_and_invalid(tmp_path, capsys):
    p = _model(tmp_path)
    assert main(["validate", str(p)]) == 0
    assert "valid:" in capsys.readouterr().out
    with zipfile.ZipFile(p) as zf:
        doc, raw = zf.read("model.json"), zf.read("arrays.npz")
    z = dict(np.load(io.BytesIO(raw)))
    z["sum_weights"] = z["sum_weights"] * 3  # weights no longer sum to one
    b = io.BytesIO()
    np.savez(b, **z)
    bad = tmp_path / "bad.spn"
    with zipfile.ZipFile(bad, "w") as zf:
        zf.writestr("model.json", doc)
        zf.writestr("arrays.npz", b.getvalue())
    assert main(["validate", str(bad)]) == 1
    assert "sum to 3" in capsys.readouterr().err
    (tmp_path / "junk.spn").write_bytes(b"junk")
    assert main(["validate", str(tmp_path / "junk.spn")]) == 1
    assert main(["validate", str(tmp_path / "none.spn")]) == 2


def test_parser_is_extensible():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert {"info", "validate"} <= set(sub.choices)
